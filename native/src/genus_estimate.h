#pragma once
// Topology from the data (issue 8): the genus of a piece of the cloud, estimated on its own, so
// that the fill-up accepts no more handles than the data show. The samples are put in cubic
// voxels a little larger than the sampling spacing, thickened by one voxel; when that solid is a
// closed shell (each of its b0 parts encloses exactly one cavity: b2 = b0), it is homotopic to the surface
// it samples, so the genus is b1 / 2, with b1 = b0 + b2 - chi (chi: Euler characteristic of the
// union of closed voxels, b2: bounded 6-connected components of the empty voxels). Voxel sizes
// are tried from the finest up; the first closed shell with an even b1 gives the estimate.
#include "types.h"

#include <vector>

namespace scanquad {

struct GenusEstimateOptions {
    std::vector<double> scales{1.0, 1.5, 2.0, 2.5};  //!< voxel sizes tried, in sampling spacings
    int max_cells = 128;                        //!< voxels per axis at most (coarser voxels beyond)
    int64_t max_points = 200000;                //!< larger clouds are estimated on an even stride
};

struct GenusEstimate {
    int64_t genus = -1;   //!< -1: no closed shell at any scale (a scan with holes): unknown
    int64_t b0 = 0, b1 = 0, b2 = 0, euler = 0;  //!< of the voxel solid at the scale used (the last tried)
    double voxel = 0.0;   //!< voxel size used
};

//! Estimates the genus of the surface the #P `points` sample, `spacing` apart (median distance to
//! the k-th neighbour). Deterministic; needs no more memory than one byte per voxel, three times.
GenusEstimate estimate_genus(const std::vector<Vec3f>& points, double spacing, const GenusEstimateOptions& options = {});

}  // namespace scanquad
