#pragma once
// Scan colours onto the quad mesh (issue 25), after meshing and from the caller's own points and
// colours (the pipeline reorders its copy of the points; this stage never sees it).
//
// Each vertex of the finished mesh takes the distance-weighted mean colour of its `neighbors`
// nearest samples on its own side of the surface. The side is the mesh's: along the vertex
// normal (area-weighted, outward), a sample counts only if it lies nearer to the vertex's sheet
// than to the next sheet of the mesh behind it (the other side of a thin part) or in front of it
// (a facing part across a narrow gap). Those sheets are found among the mesh's own vertices: the
// nearest vertex facing the other way (normals more than 90 degrees apart, not an edge neighbour)
// within one mean edge length of the vertex's normal line; the sample's offset along the normal
// must then lie between minus and plus half the distance to them. Where that band leaves a vertex
// fewer than half of `neighbors` samples while `neighbors` or more lie around it, the facing
// vertex is a fold of the mesh, not a thin part, and the band is not used.
//
// Search. The first radius holds about twice `neighbors` samples at the cloud's mean density (the
// samples per unit of the mesh's area); the reach is `radii` radii, each twice the last (at least
// half a mean edge length). A vertex takes its `neighbors` nearest samples on its side within the
// reach, looking within 1.2 first radii, else within twice that, and so on, nearest cell first,
// until it has found them within one (fewer when fewer lie within the reach). A vertex that finds
// none (vertices the fill-up laid across a hole, far from every sample) takes the mean colour of
// its coloured edge neighbours, ring after ring. Rows with a non-finite coordinate are skipped
// with their colours, and samples beyond the reach of every vertex (debris that topology="auto"
// dropped, say) never count.
//
// Cost. The samples are never put in a full index: one pass over them lists those within the
// reach of a vertex (a lookup in a small table of blocks of cells), and a counting sort in two
// levels (blocks, then cells in each block) orders them, 8 bytes each.
#include "types.h"

#include <cstdint>
#include <vector>

namespace scanquad {

enum class ColorType : uint8_t {
    UInt8,    //!< 0-255
    UInt16,   //!< 0-65535
    Float32,  //!< 0-1
    Float64,  //!< 0-1
};

//! A read-only view of a caller's #P by C array of colours (C = 3 or 4: RGB or RGBA), any strides
//! (bytes), one row per point of the PointsView it goes with.
struct ColorsView {
    const void* data = nullptr;
    std::ptrdiff_t count = 0;
    std::ptrdiff_t row_stride = 0;  //!< bytes between rows
    std::ptrdiff_t col_stride = 0;  //!< bytes between the channels of one row
    int channels = 3;
    ColorType type = ColorType::UInt8;
};

struct ColorTransferOptions {
    int neighbors = 8;   //!< k: the samples averaged per vertex
    int radii = 3;       //!< the reach in search radii, each twice the last (the first: about 2k samples)
    int threads = 0;     //!< 0: hardware concurrency (one below 200000 rows); the result is the same for every count
};

struct ColorTransferStats {
    int64_t samples = 0;          //!< rows with finite coordinates
    int64_t from_samples = 0;     //!< vertices coloured from samples on their side
    int64_t from_neighbors = 0;   //!< vertices with none within the last radius: from their neighbours
    int64_t thin_vertices = 0;    //!< vertices whose band kept out samples of a sheet behind or in front
    double first_radius = 0.0;    //!< of the search
    double reach = 0.0;           //!< the farthest a sample counts from a vertex
};

//! #V by C colours (row-major, float32, each in [0, 1]) for the vertices of `mesh`, from the
//! samples of `points` (#P by 3) and their `colors` (#P by C). Floats must lie in [0, 1] (rows
//! whose point is not finite are not read). Throws InvalidInput when the row counts differ, C is
//! not 3 or 4, a float colour of a finite point is not a number in [0, 1], no row is finite, or
//! the mesh has no vertices or more than 2^32 rows are given. Never prints; deterministic for any
//! thread count.
std::vector<float> transfer_colors(const PointsView& points, const ColorsView& colors, const Mesh& mesh,
                                   const ColorTransferOptions& options, ColorTransferStats& stats);

}  // namespace scanquad
