#pragma once
// Topology from the data (issue 8): the genus of a piece of the cloud, estimated on its own, so
// that the fill-up accepts no more handles than the data show. The samples are put in cubic
// voxels a little larger than the sampling spacing, thickened (a shell); its cavities (empty
// voxels the outside does not reach) are filled, which gives the solid the surface bounds, and
// the solid is eroded by less than it was thickened (a closing: the noise's narrow tunnels stay
// shut; where that leaves no cavity, a part thinner than the thickening, the plain thickening of
// one voxel is used if it finds as many tunnels). That solid's complement is connected, so its genus is b1 = b0 - chi (chi: Euler
// characteristic of the union of its closed voxels). Thin parts (ears, fins, tusks) only fill the
// solid in where the shell touches itself, so they split the inside into several cavities without
// changing it (issue 23: the elephant, genus 3, split into 66 cavities, which an estimate from the
// shell's own Betti numbers could not use). A voxel size is trusted when every part of the solid
// holds a cavity (an open scan leaks: none). Voxel sizes are tried from the finest up, each at
// three jittered sizes, and the first with at least two trusted ones gives the median of them.
#include "types.h"

#include <vector>

namespace scanquad {

struct GenusEstimateOptions {
    std::vector<double> scales{1.0, 1.5, 2.0, 2.5};  //!< voxel sizes tried, in sampling spacings
    std::vector<double> jitter{0.9, 1.0, 1.1};  //!< each scale at these multiples: the median of the trusted estimates
    int closing = 1;                            //!< voxels: thickened by 1 + this, eroded by this after the cavities are filled
    int max_cells = 256;                        //!< voxels per axis at most (coarser voxels beyond)
    int64_t max_points = 200000;                //!< larger clouds are estimated on an even stride
};

struct GenusEstimate {
    int64_t genus = -1;   //!< -1: no closed shell at any scale (a scan with holes): unknown
    //! Of the filled voxel solid at the scale used (the last tried): parts, tunnels (its genus),
    //! the shell's cavities (6-connected), Euler characteristic.
    int64_t b0 = 0, b1 = 0, b2 = 0, euler = 0;
    double voxel = 0.0;   //!< voxel size used
};

//! Estimates the genus of the surface the #P `points` sample, `spacing` apart (median distance to
//! the k-th neighbour). Deterministic; needs no more memory than one byte per voxel, three times.
GenusEstimate estimate_genus(const std::vector<Vec3f>& points, double spacing, const GenusEstimateOptions& options = {});

}  // namespace scanquad
