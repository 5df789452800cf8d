#pragma once
// The faces around each vertex of a quad mesh, in compressed rows (face order within a row: by
// face index). Shared by the stages that walk a mesh's vertex stars.
#include "types.h"

namespace scanquad {

struct VertexFaces {
    std::vector<int64_t> start;   //!< #V + 1 row offsets into `faces`
    std::vector<int32_t> faces;

    explicit VertexFaces(const Mesh& m) {
        const size_t nv = m.vertices.size();
        start.assign(nv + 1, 0);
        for (const Quad& q : m.quads)
            for (int32_t v : q) ++start[size_t(v) + 1];
        for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
        faces.resize(size_t(start[nv]));
        std::vector<int64_t> fill(start.begin(), start.end() - 1);
        for (size_t f = 0; f < m.quads.size(); ++f)
            for (int32_t v : m.quads[f]) faces[size_t(fill[size_t(v)]++)] = int32_t(f);
    }
    const int32_t* begin(size_t v) const { return faces.data() + start[v]; }
    const int32_t* end(size_t v) const { return faces.data() + start[v + 1]; }
};

}  // namespace scanquad
