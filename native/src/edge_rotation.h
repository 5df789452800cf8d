#pragma once
// Edge rotation in a closed quad mesh (Tarini et al. 2010), shared by the singularity reduction
// and the reconnection of bad quads: the two quads on an edge form a hexagon, and the edge is
// replaced by one of the hexagon's two other diagonals.
#include "types.h"

namespace scanquad {

//! The corner of `q` holding vertex v, or -1.
inline int corner_of(const Quad& q, int32_t v) {
    for (int k = 0; k < 4; ++k)
        if (q[size_t(k)] == v) return k;
    return -1;
}

//! The hexagon v a b u c d about the edge u -> v of quad f1 = (u v a b) and the quad f2 = (v u c d)
//! across it.
struct EdgeHexagon {
    int32_t f1 = -1, f2 = -1;
    int32_t u = -1, v = -1, a = -1, b = -1, c = -1, d = -1;
};

//! The hexagon about the edge from corner k to k+1 of face f1; `faces_around(x)` gives the faces
//! at vertex x as a (begin, end) pair of pointers. False when no face is across the edge or the
//! hexagon repeats a vertex.
template <class FacesAround>
bool edge_hexagon(const std::vector<Quad>& quads, int32_t f1, int k, const FacesAround& faces_around, EdgeHexagon& h) {
    const Quad& q1 = quads[size_t(f1)];
    h.f1 = f1;
    h.u = q1[size_t(k)];
    h.v = q1[size_t((k + 1) % 4)];
    h.a = q1[size_t((k + 2) % 4)];
    h.b = q1[size_t((k + 3) % 4)];
    h.f2 = -1;
    const auto [begin, end] = faces_around(h.v);
    for (const int32_t* g = begin; g != end; ++g) {
        const Quad& q = quads[size_t(*g)];
        if (*g != f1 && q[size_t((corner_of(q, h.v) + 1) % 4)] == h.u) h.f2 = *g;
    }
    if (h.f2 < 0) return false;
    const Quad& q2 = quads[size_t(h.f2)];
    const int l = corner_of(q2, h.u);
    h.c = q2[size_t((l + 1) % 4)];
    h.d = q2[size_t((l + 2) % 4)];
    const int32_t hex[6] = {h.v, h.a, h.b, h.u, h.c, h.d};
    for (int i = 0; i < 6; ++i)
        for (int j = i + 1; j < 6; ++j)
            if (hex[i] == hex[j]) return false;
    return true;
}

//! The new diagonal's ends: option 0, a and c; option 1, b and d.
inline std::pair<int32_t, int32_t> rotated_diagonal(const EdgeHexagon& h, int option) {
    return option == 0 ? std::make_pair(h.a, h.c) : std::make_pair(h.b, h.d);
}

//! The quads that replace f1 and f2 after the rotation `option`.
inline std::pair<Quad, Quad> rotated_quads(const EdgeHexagon& h, int option) {
    return option == 0 ? std::make_pair(Quad{h.a, h.b, h.u, h.c}, Quad{h.c, h.d, h.v, h.a})
                       : std::make_pair(Quad{h.b, h.u, h.c, h.d}, Quad{h.d, h.v, h.a, h.b});
}

}  // namespace scanquad
