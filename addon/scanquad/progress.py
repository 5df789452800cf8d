"""One forward-only progress over a whole run, from the native stages' own (stage, fraction) calls.

quad_mesh reports each stage from 0 to 1 in turn (and, with topology "auto", the stages again for
every piece of the cloud). RunProgress turns those calls into one fraction of the whole run that
never goes back: every stage the options will run gets a share (its typical share of the time,
measured on the bundled bunny and CGAL's kitten), stages that turn out not to be needed are skipped
over, and a run of several jobs (objects, files) gives each a share by its number of points. No bpy.
"""

from __future__ import annotations

#: typical relative cost of each stage (quality and detail presets, 3000 faces: report["seconds"])
STAGE_COST = {
    "components": 0.02, "genus_estimate": 0.03,
    "input": 0.005, "surface_graph": 0.05, "kdtree": 0.03, "leaf_fit": 0.02, "tiles": 0.01, "orient_tiles": 0.05,
    "interconnect": 0.05, "fillup": 0.12, "sample_index": 0.01, "singularities": 0.15,
    "untangle": 0.03, "smoothing": 0.2, "subdivision": 0.4, "corners": 0.03, "unfold": 0.15,
    "reconnect": 0.08, "orient": 0.005,
}
#: what the status line calls each stage
STAGE_TEXT = {
    "components": "finding the pieces", "genus_estimate": "counting handles", "input": "reading points",
    "surface_graph": "linking neighbouring points", "kdtree": "splitting the cloud", "leaf_fit": "fitting leaves", "tiles": "building tiles",
    "orient_tiles": "orienting tiles", "interconnect": "joining tiles", "fillup": "closing the surface",
    "sample_index": "indexing the scan", "singularities": "reducing singularities",
    "untangle": "untangling folds", "smoothing": "smoothing", "subdivision": "subdividing",
    "corners": "repairing corners", "unfold": "unfolding pleats", "reconnect": "reconnecting bad quads",
    "orient": "orienting outward", "edge_length_run": "correcting the edge length",
}
#: with topology "auto" the share of the pieces' stages that the first piece's run may take; any
#: further piece takes the same share of what is left (their number is known only as they come)
FIRST_PIECE = 0.9


def stage_text(stage):
    return STAGE_TEXT.get(stage, str(stage).replace("_", " "))


def planned_stages(options):
    """The stage names one piece's run goes through with these quad_mesh options, in order."""
    o = options
    smooth = o.get("smooth_iterations", 0) > 0
    levels = o.get("subdivision_levels", 0)
    samples = (o.get("reduce_singularities") or o.get("untangle") or o.get("repair_corners")
               or o.get("reconnect_bad_quads") or smooth or (levels > 0 and o.get("project_subdivision", True)))
    stages = ["input"] + (["surface_graph"] if o.get("surface_adjacency") else []) + [
        "kdtree", "leaf_fit", "tiles", "orient_tiles", "interconnect", "fillup"]
    for name, wanted in (("sample_index", samples), ("singularities", o.get("reduce_singularities")),
                         ("untangle", o.get("untangle")), ("smoothing", smooth),
                         ("subdivision", levels > 0), ("corners", o.get("repair_corners")),
                         ("unfold", o.get("untangle") and o.get("unfold_pleats")),
                         ("reconnect", o.get("reconnect_bad_quads"))):
        if wanted:
            stages.append(name)
    return stages + ["orient"]


class RunProgress:
    """The whole run's fraction in [0, 1] from quad_mesh's progress calls, never going back.

    jobs: the point count of each job, in the order they run; options: the quad_mesh options
    (the same for every job); several_runs: True when a job may take more than one run (an edge
    length: density.quad_mesh). Call start_job(index) before each job, update(stage, fraction) from
    its progress callback and finish_job() after it; read fraction, stage and piece.

    A job's range is shared by its runs (with several_runs, run r starts at 1 - 1/2**r of the range
    and takes half of what is left); a run's by the components stage and
    the pieces (see FIRST_PIECE); a piece's by its stages, by STAGE_COST.
    """

    def __init__(self, jobs, options, several_runs=False):
        counts = [max(1, int(n)) for n in jobs] or [1]
        total = float(sum(counts))
        self.job_shares = [n / total for n in counts]
        self.job_starts = [sum(counts[:i]) / total for i in range(len(counts))]
        self.auto = options.get("topology") == "auto"
        head = ["components"] if self.auto else []
        self.piece_stages = (["genus_estimate"] if self.auto else []) + planned_stages(options)
        self.head = _shares(head, extra=self.piece_stages)
        self.pieces_from = sum(width for _, width in self.head.values())
        self.in_piece = _shares(self.piece_stages)
        self.several_runs = bool(several_runs)
        self.fraction = 0.0
        self.stage = "starting"
        self.job = 0
        self._reset_job()

    def _reset_job(self):
        self.run = 0
        self.piece = 0            # the piece being meshed: 1, 2, ...
        self._piece = None        # (start, span) of the current piece within the run's range
        self._last_index = -1     # index in piece_stages of the last stage seen

    def start_job(self, index):
        self.job = index
        self._reset_job()
        self.stage = "starting"
        self._advance(self.job_starts[index])

    def finish_job(self):
        self._advance(self.job_starts[self.job] + self.job_shares[self.job])

    def _advance(self, value):
        self.fraction = min(1.0, max(self.fraction, value))
        return self.fraction

    def _run_range(self):
        share = self.job_shares[self.job]
        if not self.several_runs:
            return self.job_starts[self.job], share
        return self.job_starts[self.job] + share * (1.0 - 0.5 ** self.run), share * 0.5 ** (self.run + 1)

    def update(self, stage, fraction):
        """Take one progress call; returns the whole run's fraction."""
        fraction = min(max(float(fraction), 0.0), 1.0)
        self.stage = str(stage)
        if stage == "edge_length_run":  # density.quad_mesh starts its run number `fraction`
            self.run = int(fraction)
            self.piece, self._piece, self._last_index = 0, None, -1
            return self._advance(self._run_range()[0])
        start, span = self._run_range()
        if stage in self.head:
            at, width = self.head[stage]
            return self._advance(start + span * (at + width * fraction))
        if stage not in self.in_piece:
            return self.fraction  # a stage this model does not know: the bar holds
        index = self.piece_stages.index(stage)
        if self._piece is None or index < self._last_index:
            self._new_piece()
        self._last_index = index
        at, width = self.in_piece[stage]
        piece_at, piece_span = self._piece
        return self._advance(start + span * (piece_at + piece_span * (at + width * fraction)))

    def _new_piece(self):
        """The first piece takes FIRST_PIECE of what the components stage leaves (all of it without
        topology "auto"); every later one the same share of what the pieces before it left."""
        self.piece += 1
        begin = self.pieces_from if self._piece is None else self._piece[0] + self._piece[1]
        self._piece = (begin, (1.0 - begin) * (FIRST_PIECE if self.auto else 1.0))


def _shares(stages, extra=()):
    """{stage: (start, width)} of the stages, by STAGE_COST, as shares of stages + extra."""
    cost = [STAGE_COST.get(s, 0.02) for s in stages]
    whole = sum(cost) + sum(STAGE_COST.get(s, 0.02) for s in extra)
    return {s: (sum(cost[:i]) / whole, cost[i] / whole) for i, s in enumerate(stages)}
