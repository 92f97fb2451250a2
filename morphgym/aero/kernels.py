"""Vortex-lattice kernels (Katz & Plotkin ch. 10-12; paper section II, eqs. 1-3).

Pure functions over flat float64 arrays. A horseshoe j is the bound segment
A_j -> B_j plus two semi-infinite trailing legs along the unit wake direction
d (vortex running in from infinity to A_j, out from B_j to infinity). Unit
circulation; the 1/(4 pi) is included.

Core: a Rankine-like regularisation, ``h / (h^2 + eps^2)`` in place of 1/h for
perpendicular distance h from a vortex line, so that no influence is singular.
A point on a bound line (its own midpoint) gets (to rounding) zero from that
line; the solver's induced-velocity kernel sets that term to exactly zero.

Two families:

* reference kernels (:func:`horseshoe_velocity`, :func:`aic_matrix`,
  :func:`velocity_matrices`, :func:`air_velocity`, :func:`normal_rhs`): one
  horseshoe per (target, panel) pair, panels given by their end points;
  simple, for tests, diagnostics and other callers;
* lattice kernels (the solver's path, :class:`~morphgym.aero.vlm.VortexLattice`):

  - panels come in *runs*, strips in which panel j's B is panel j+1's A,
    stored once as vertices ``V`` (3, nv) (run r: panels ``rptr[r]:rptr[r+1]``,
    vertex of panel j's A ``rvtx[r] + j - rptr[r]``, its B the next vertex). A
    trailing leg belongs to a vertex, so it is evaluated once per vertex
    rather than twice per panel;
  - geometry rotated into the *wake frame* (:func:`wake_setup`: legs along
    +x), where a leg's cross product d x r = (0, -r_z, r_y) costs nothing;
    the bound leg as l x r1 (r2 = r1 - l);
  - per influence one reciprocal square root (single-precision estimate and
    two Newton steps, to ~1 ulp) and two divisions;
  - blocks of 256 panels, so that a block's arrays stay in the L1 cache;
    loops without branches and with unit stride, so that they vectorise
    (fastmath, ``error_model="numpy"``: no zero-division checks; slices so
    that no index can be negative).

  The same formulas as the reference kernels: entries agree to ~1e-15
  relative (extended-precision check), solver loads to ~1e-13.

Results are bit-for-bit reproducible run to run: no threads, fixed summation
order; and a solve does not depend on what was cached before it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from morphgym.aero.records import Factors, Flight, Lattice, Loads, PanelProps, Panels, WakeFrame

_INV4PI = 1.0 / (4.0 * np.pi)
_FAST = dict(cache=True, fastmath=True, error_model="numpy")


@njit(fastmath=True, error_model="numpy", inline="always")
def _horseshoe(P, A, B, d, eps2):
    """Velocity at P induced by a unit horseshoe (A, B, d); returns (u, v, w).

    P, A, B, d: (x, y, z) triples of floats; eps2: the core radius squared, m^2.
    """
    px, py, pz = P
    ax, ay, az = A
    bx, by, bz = B
    dx, dy, dz = d
    # r1 = P - A, r2 = P - B
    r1x = px - ax
    r1y = py - ay
    r1z = pz - az
    r2x = px - bx
    r2y = py - by
    r2z = pz - bz
    n1 = np.sqrt(r1x * r1x + r1y * r1y + r1z * r1z)
    n2 = np.sqrt(r2x * r2x + r2y * r2y + r2z * r2z)
    inv1 = 1.0 / (n1 + 1e-300)
    inv2 = 1.0 / (n2 + 1e-300)
    # bound leg A -> B
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    r0x = bx - ax
    r0y = by - ay
    r0z = bz - az
    l0sq = r0x * r0x + r0y * r0y + r0z * r0z
    den = cx * cx + cy * cy + cz * cz + eps2 * l0sq
    proj = (r0x * r1x + r0y * r1y + r0z * r1z) * inv1 - (r0x * r2x + r0y * r2y + r0z * r2z) * inv2
    f = proj / den
    u = cx * f
    v = cy * f
    w = cz * f
    # trailing leg from B to infinity along d: (d x r2)/(|d x r2|^2 + eps^2) (1 + d.r2/|r2|)
    ex = dy * r2z - dz * r2y
    ey = dz * r2x - dx * r2z
    ez = dx * r2y - dy * r2x
    f = (1.0 + (dx * r2x + dy * r2y + dz * r2z) * inv2) / (ex * ex + ey * ey + ez * ez + eps2)
    u += ex * f
    v += ey * f
    w += ez * f
    # trailing leg from infinity into A: minus a leg from A to infinity
    ex = dy * r1z - dz * r1y
    ey = dz * r1x - dx * r1z
    ez = dx * r1y - dy * r1x
    f = (1.0 + (dx * r1x + dy * r1y + dz * r1z) * inv1) / (ex * ex + ey * ey + ez * ez + eps2)
    u -= ex * f
    v -= ey * f
    w -= ez * f
    return u * _INV4PI, v * _INV4PI, w * _INV4PI


@njit(cache=True)
def horseshoe_velocity(P, A, B, d, eps):
    """Velocity (3,) at point P (3,) from one unit horseshoe; for tests and diagnostics."""
    u, v, w = _horseshoe(
        (P[0], P[1], P[2]), (A[0], A[1], A[2]), (B[0], B[1], B[2]), (d[0], d[1], d[2]), eps * eps
    )
    return np.array([u, v, w])


@njit(**_FAST)
def aic_matrix(P, nrm, A, B, d, eps, out):
    """Normal-wash influence matrix out[i, j] = n_i . v_j(P_i) (paper eq. 1, left side).

    P, nrm: (M, 3) targets and their normals; A, B: (N, 3) bound legs; d: (3,)
    unit wake direction; eps: core radius, m; out: (M, N).
    """
    n = A.shape[0]
    ax = np.ascontiguousarray(A[:, 0])
    ay = np.ascontiguousarray(A[:, 1])
    az = np.ascontiguousarray(A[:, 2])
    bx = np.ascontiguousarray(B[:, 0])
    by = np.ascontiguousarray(B[:, 1])
    bz = np.ascontiguousarray(B[:, 2])
    dx, dy, dz = d[0], d[1], d[2]
    eps2 = eps * eps
    for i in range(P.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        nx, ny, nz = nrm[i, 0], nrm[i, 1], nrm[i, 2]
        row = out[i]
        for j in range(n):
            u, v, w = _horseshoe(
                (px, py, pz), (ax[j], ay[j], az[j]), (bx[j], by[j], bz[j]), (dx, dy, dz), eps2
            )
            row[j] = nx * u + ny * v + nz * w


@njit(**_FAST)
def velocity_matrices(P, A, B, d, eps, Wx, Wy, Wz):
    """Induced-velocity matrices: W*[i, j] = component of v_j(P_i); each (M, N)."""
    n = A.shape[0]
    ax = np.ascontiguousarray(A[:, 0])
    ay = np.ascontiguousarray(A[:, 1])
    az = np.ascontiguousarray(A[:, 2])
    bx = np.ascontiguousarray(B[:, 0])
    by = np.ascontiguousarray(B[:, 1])
    bz = np.ascontiguousarray(B[:, 2])
    dx, dy, dz = d[0], d[1], d[2]
    eps2 = eps * eps
    for i in range(P.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        rx = Wx[i]
        ry = Wy[i]
        rz = Wz[i]
        for j in range(n):
            u, v, w = _horseshoe(
                (px, py, pz), (ax[j], ay[j], az[j]), (bx[j], by[j], bz[j]), (dx, dy, dz), eps2
            )
            rx[j] = u
            ry[j] = v
            rz[j] = w


@njit(cache=True)
def air_velocity(X, V_b, omega_b, wind_b, Vm, out):
    """Air-relative velocity at body points X (N, 3): wind - V_b - omega x r - v'(r)."""
    for i in range(X.shape[0]):
        x, y, z = X[i, 0], X[i, 1], X[i, 2]
        out[i, 0] = wind_b[0] - V_b[0] - (omega_b[1] * z - omega_b[2] * y) - Vm[i, 0]
        out[i, 1] = wind_b[1] - V_b[1] - (omega_b[2] * x - omega_b[0] * z) - Vm[i, 1]
        out[i, 2] = wind_b[2] - V_b[2] - (omega_b[0] * y - omega_b[1] * x) - Vm[i, 2]


@njit(cache=True)
def normal_rhs(nrm, vair, out):
    """Right-hand side of eq. 1: out_i = -n_i . v_air(C_i)."""
    for i in range(nrm.shape[0]):
        out[i] = -(nrm[i, 0] * vair[i, 0] + nrm[i, 1] * vair[i, 1] + nrm[i, 2] * vair[i, 2])


# ---------------------------------------------------------------- lattice kernels
_CHUNK = 256  # panels per cache block of the influence loops (~25 kB of scratch)
_MAX_REFINE = 10  # mixed-precision refinement steps before giving up


@njit(**_FAST)
def lattice_vertices(A, B, rptr, rvtx, V):
    """Vertices V (3, nv) of the runs from posed bound legs A, B (N, 3) (see module doc)."""
    for r in range(rptr.shape[0] - 1):
        j0 = rptr[r]
        j1 = rptr[r + 1]
        a0 = rvtx[r]
        for j in range(j0, j1):
            for c in range(3):
                V[c, a0 + j - j0] = A[j, c]
        for c in range(3):
            V[c, a0 + j1 - j0] = B[j1 - 1, c]


@njit(cache=True, error_model="numpy")
def pose_lattice(design, body, R, t, rptr, rvtx, posed, V):
    """Posed panel points (X = R[body] @ X0 + t[body]), normals and lattice vertices.

    design, posed: :class:`~morphgym.aero.records.Panels` (or their fields as plain
    tuples), the design pose and the posed panels (out); body (N,) int64 rigid body
    of each panel, R (nb, 3, 3), t (nb, 3) m its pose; rptr, rvtx the runs; V (3, nv)
    out. As :func:`morphgym.geometry.kinematics.transform_points` and
    ``rotate_vectors`` (same arithmetic) on A, B, C, M and the normals in one pass,
    then :func:`lattice_vertices`.
    """
    design = Panels(*design)
    posed = Panels(*posed)
    A0, B0, C0, M0, n0 = design.A_b, design.B_b, design.C_b, design.M_b, design.n_b
    A, B, C, M, nrm = posed.A_b, posed.B_b, posed.C_b, posed.M_b, posed.n_b
    for i in range(A0.shape[0]):
        k = body[i]
        for a in range(3):
            r0, r1, r2, ta = R[k, a, 0], R[k, a, 1], R[k, a, 2], t[k, a]
            A[i, a] = r0 * A0[i, 0] + r1 * A0[i, 1] + r2 * A0[i, 2] + ta
            B[i, a] = r0 * B0[i, 0] + r1 * B0[i, 1] + r2 * B0[i, 2] + ta
            C[i, a] = r0 * C0[i, 0] + r1 * C0[i, 1] + r2 * C0[i, 2] + ta
            M[i, a] = r0 * M0[i, 0] + r1 * M0[i, 1] + r2 * M0[i, 2] + ta
            nrm[i, a] = r0 * n0[i, 0] + r1 * n0[i, 1] + r2 * n0[i, 2]
    lattice_vertices(A, B, rptr, rvtx, V)


@njit(**_FAST)
def wake_setup(d, C, nrm, M, V, A, B, frame):
    """Wake frame and the solver's copies of the geometry in it.

    d (3,): unit wake direction; C, nrm, M (N, 3): control points, normals, bound
    midpoints and V (3, nv): vertices (body axes, stretched with Prandtl-Glauert);
    A, B (N, 3): the posed bound legs. Out: ``frame``, a
    :class:`~morphgym.aero.records.WakeFrame` (or its fields as a plain tuple):
    Q (3, 3) rotation, rows (d, e2, e3) right-handed, Q @ d = x (exact for
    d = -x); C_w, n_w, M_w, V_w the targets, normals, midpoints and vertices,
    rotated; E_b (N, 3, 3) per-panel orthonormal bases (e1, e2, l/|l|),
    right-handed, l = B - A (body axes); E_w[i, r] = Q @ E_b[i, r]. The loads
    need only the induced velocity across each bound leg (v x l), so the solver
    stores its components along e1 and e2, along l only for Prandtl-Glauert.
    """
    frame = WakeFrame(*frame)
    Q, Cw, nw, Mw, Vw = frame.Q, frame.C_w, frame.n_w, frame.M_w, frame.V_w
    E, Ew = frame.E_b, frame.E_w
    dx, dy, dz = d[0], d[1], d[2]
    # e2 = unit(d x a), a the axis least aligned with d; e3 = d x e2
    if abs(dx) <= abs(dy) and abs(dx) <= abs(dz):
        ax, ay, az = 0.0, dz, -dy
    elif abs(dy) <= abs(dz):
        ax, ay, az = -dz, 0.0, dx
    else:
        ax, ay, az = dy, -dx, 0.0
    s = 1.0 / np.sqrt(ax * ax + ay * ay + az * az)
    ax *= s
    ay *= s
    az *= s
    Q[0, 0], Q[0, 1], Q[0, 2] = dx, dy, dz
    Q[1, 0], Q[1, 1], Q[1, 2] = ax, ay, az
    Q[2, 0] = dy * az - dz * ay
    Q[2, 1] = dz * ax - dx * az
    Q[2, 2] = dx * ay - dy * ax
    for i in range(C.shape[0]):
        for c in range(3):
            Cw[i, c] = Q[c, 0] * C[i, 0] + Q[c, 1] * C[i, 1] + Q[c, 2] * C[i, 2]
            nw[i, c] = Q[c, 0] * nrm[i, 0] + Q[c, 1] * nrm[i, 1] + Q[c, 2] * nrm[i, 2]
            Mw[i, c] = Q[c, 0] * M[i, 0] + Q[c, 1] * M[i, 1] + Q[c, 2] * M[i, 2]
    for i in range(V.shape[1]):
        x, y, z = V[0, i], V[1, i], V[2, i]
        for c in range(3):
            Vw[c, i] = Q[c, 0] * x + Q[c, 1] * y + Q[c, 2] * z
    for i in range(A.shape[0]):
        lx = B[i, 0] - A[i, 0]
        ly = B[i, 1] - A[i, 1]
        lz = B[i, 2] - A[i, 2]
        s = 1.0 / np.sqrt(lx * lx + ly * ly + lz * lz)
        lx *= s
        ly *= s
        lz *= s
        # e1 = unit(l x a), a the axis least aligned with l
        if abs(lx) <= abs(ly) and abs(lx) <= abs(lz):
            ex, ey, ez = 0.0, lz, -ly
        elif abs(ly) <= abs(lz):
            ex, ey, ez = -lz, 0.0, lx
        else:
            ex, ey, ez = ly, -lx, 0.0
        s = 1.0 / np.sqrt(ex * ex + ey * ey + ez * ez)
        ex *= s
        ey *= s
        ez *= s
        E[i, 0, 0] = ex
        E[i, 0, 1] = ey
        E[i, 0, 2] = ez
        E[i, 1, 0] = ly * ez - lz * ey
        E[i, 1, 1] = lz * ex - lx * ez
        E[i, 1, 2] = lx * ey - ly * ex
        E[i, 2, 0] = lx
        E[i, 2, 1] = ly
        E[i, 2, 2] = lz
        for r in range(3):
            x, y, z = E[i, r, 0], E[i, r, 1], E[i, r, 2]
            for c in range(3):
                Ew[i, r, c] = Q[c, 0] * x + Q[c, 1] * y + Q[c, 2] * z


@njit(fastmath=True, error_model="numpy", inline="always")
def _rsqrt(s):
    """1/sqrt(s) for s > 1e-38: single-precision estimate, two Newton steps (~1 ulp)."""
    y = np.float64(np.float32(1.0) / np.sqrt(np.float32(s)))
    y = y * (1.5 - 0.5 * s * y * y)
    return y * (1.5 - 0.5 * s * y * y)


@njit(fastmath=True, error_model="numpy", inline="always")
def _lattice_soa(V, rptr, rvtx, eps2, G):
    """Flat lattice arrays in G (>= 11, >= N + 1).

    Rows 0-7, per panel: A (x, y, z), l = B - A (x, y, z), |l|^2, eps^2 |l|^2;
    column N is padding (A = 0), so that vertex loops can run over N + 1 entries.
    Rows 8-10, per run: its end vertex (the B of its last panel).
    """
    vx = V[0]
    vy = V[1]
    vz = V[2]
    nr = rptr.shape[0] - 1
    for r in range(nr):
        j0 = rptr[r]
        a0 = rvtx[r] - j0
        j1 = rptr[r + 1]
        for j in range(j0, j1):
            x0, y0, z0 = vx[a0 + j], vy[a0 + j], vz[a0 + j]
            x = vx[a0 + j + 1] - x0
            y = vy[a0 + j + 1] - y0
            z = vz[a0 + j + 1] - z0
            ll = x * x + y * y + z * z
            G[0, j] = x0
            G[1, j] = y0
            G[2, j] = z0
            G[3, j] = x
            G[4, j] = y
            G[5, j] = z
            G[6, j] = ll
            G[7, j] = eps2 * ll
        G[8, r] = vx[a0 + j1]
        G[9, r] = vy[a0 + j1]
        G[10, r] = vz[a0 + j1]
    n = rptr[nr]
    for c in range(8):
        G[c, n] = 0.0


@njit(fastmath=True, error_model="numpy", inline="always")
def _chunk_ends(rptr, e_lo, j1):
    """First run index >= e_lo whose last panel is >= j1 (runs ending before j1 precede it)."""
    nr = rptr.shape[0] - 1
    e = e_lo
    while e < nr and rptr[e + 1] - 1 < j1:
        e += 1
    return e


@njit(**_FAST)
def lattice_aic(P, nrm, V, rptr, rvtx, eps, out, work):
    """Normal-wash influence matrix out[i, j] = n_i . v_j(P_i) (paper eq. 1, left side).

    All in the wake frame (trailing legs along +x, see :func:`wake_setup`).
    P, nrm: (M, 3) targets and unit normals; V, rptr, rvtx: the lattice (module
    doc); eps: core radius, m; out: (M, N), C order; work: (17, >= N + 2)
    scratch. Same values as :func:`aic_matrix`, to rounding.

    In blocks of panels (so that a block's data stay in the L1 cache), per
    target: a vertex pass over the panels' A (1/|r| and the normal wash of the
    leg from the vertex to infinity), written as A-side and B-side values (B =
    the next panel's A), the B side then corrected at the run ends with the end
    vertices; a panel pass (bound leg plus leg(B) - leg(A)). All loops have unit
    stride and no branches.
    """
    n = out.shape[1]
    eps2 = eps * eps
    _lattice_soa(V, rptr, rvtx, eps2, work)
    ex = work[8]
    ey = work[9]
    ez = work[10]
    SA = work[11]
    TA = work[12]
    SB = work[13]
    TB = work[14]
    SE = work[15]
    TE = work[16]
    e_lo = 0
    for j0 in range(0, n, _CHUNK):
        m = min(_CHUNK, n - j0)
        e_hi = _chunk_ends(rptr, e_lo, j0 + m)
        ax = work[0, j0:]
        ay = work[1, j0:]
        az = work[2, j0:]
        lx = work[3, j0:]
        ly = work[4, j0:]
        lz = work[5, j0:]
        ll = work[6, j0:]
        el = work[7, j0:]
        for i in range(P.shape[0]):
            px, py, pz = P[i, 0], P[i, 1], P[i, 2]
            nx = nrm[i, 0] * _INV4PI
            ny = nrm[i, 1] * _INV4PI
            nz = nrm[i, 2] * _INV4PI
            # leg from a vertex to infinity along x, with r = P - vertex, x cross r =
            # (0, -r_z, r_y): (x cross r)/(|x cross r|^2 + eps^2) (1 + r_x/|r|) / (4 pi)
            for v in range(m + 1):
                rx = px - ax[v]
                ry = py - ay[v]
                rz = pz - az[v]
                h = ry * ry + rz * rz
                inv = _rsqrt(max(rx * rx + h, 1e-30))
                t = (nz * ry - ny * rz) * ((1.0 + rx * inv) / (h + eps2))
                SA[v] = inv
                TA[v] = t
                SB[v] = inv
                TB[v] = t
            X = ex[e_lo:e_hi]
            Y = ey[e_lo:e_hi]
            Z = ez[e_lo:e_hi]
            S = SE[e_lo:e_hi]
            T = TE[e_lo:e_hi]
            for r in range(X.shape[0]):
                rx = px - X[r]
                ry = py - Y[r]
                rz = pz - Z[r]
                h = ry * ry + rz * rz
                inv = _rsqrt(max(rx * rx + h, 1e-30))
                S[r] = inv
                T[r] = (nz * ry - ny * rz) * ((1.0 + rx * inv) / (h + eps2))
            for r in range(e_lo, e_hi):
                k = rptr[r + 1] - j0
                SB[k] = SE[r]
                TB[k] = TE[r]
            # bound leg A -> B, r2 = r1 - l:
            # (l x r1)/(|l x r1|^2 + eps^2 |l|^2) l.(r1/|r1| - r2/|r2|) / (4 pi)
            row = out[i, j0:]
            for k in range(m):
                r1x = px - ax[k]
                r1y = py - ay[k]
                r1z = pz - az[k]
                cx = ly[k] * r1z - lz[k] * r1y
                cy = lz[k] * r1x - lx[k] * r1z
                cz = lx[k] * r1y - ly[k] * r1x
                den = cx * cx + cy * cy + cz * cz + el[k]
                lr = lx[k] * r1x + ly[k] * r1y + lz[k] * r1z
                proj = lr * (SA[k] - SB[k + 1]) + ll[k] * SB[k + 1]
                row[k] = (nx * cx + ny * cy + nz * cz) * (proj / den) + (TB[k + 1] - TA[k])
        e_lo = e_hi


@njit(**_FAST, inline="always")
def _legs(P, ends, m, eps2, e, ncomp, out):
    """Vertex pass of :func:`lattice_induced` over m vertices: 1/(4 pi |r|), projected legs.

    P: the target (x, y, z); ends: the vertices' coordinate arrays (X, Y, Z); e: the
    y, z components of the target's basis (e1y, e1z, e2y, e2z, e3y, e3z); out: the
    arrays (S, T1, T2, T3) to fill (T3 only with ncomp = 3). Wake frame.
    """
    px, py, pz = P
    X, Y, Z = ends
    e1y, e1z, e2y, e2z, e3y, e3z = e
    S, T1, T2, T3 = out
    if ncomp == 3:
        for v in range(m):
            rx = px - X[v]
            ry = py - Y[v]
            rz = pz - Z[v]
            h = ry * ry + rz * rz
            inv = _rsqrt(max(rx * rx + h, 1e-30))
            S[v] = inv * _INV4PI
            g = (1.0 + rx * inv) / (h + eps2) * _INV4PI
            T1[v] = (e1z * ry - e1y * rz) * g
            T2[v] = (e2z * ry - e2y * rz) * g
            T3[v] = (e3z * ry - e3y * rz) * g
    else:
        for v in range(m):
            rx = px - X[v]
            ry = py - Y[v]
            rz = pz - Z[v]
            h = ry * ry + rz * rz
            inv = _rsqrt(max(rx * rx + h, 1e-30))
            S[v] = inv * _INV4PI
            g = (1.0 + rx * inv) / (h + eps2) * _INV4PI
            T1[v] = (e1z * ry - e1y * rz) * g
            T2[v] = (e2z * ry - e2y * rz) * g


@njit(**_FAST)
def lattice_induced(P, Ew, ncomp, V, rptr, rvtx, eps, W, work):
    """Projected induced-velocity matrices W[r, i, j] = e_r(i) . v_j(P_i), r < ncomp.

    Wake frame (as :func:`lattice_aic`, same scheme); P (N, 3): the bound
    midpoints, P_i on panel i's bound leg, which induces nothing there (its
    term, numerically rounding noise times 1/eps^2, is set to zero); Ew (N, 3, 3)
    bases from :func:`wake_setup`; W (>= ncomp, N, N); work (23, >= N + 2).
    """
    n = W.shape[2]
    eps2 = eps * eps
    _lattice_soa(V, rptr, rvtx, eps2, work)
    ex = work[8]
    ey = work[9]
    ez = work[10]
    SA = work[11]
    TA1 = work[12]
    TA2 = work[13]
    TA3 = work[14]
    SB = work[15]
    TB1 = work[16]
    TB2 = work[17]
    TB3 = work[18]
    SE = work[19]
    TE1 = work[20]
    TE2 = work[21]
    TE3 = work[22]
    W1 = W[0]
    W2 = W[1]
    W3 = W[ncomp - 1]
    e_lo = 0
    for j0 in range(0, n, _CHUNK):
        m = min(_CHUNK, n - j0)
        e_hi = _chunk_ends(rptr, e_lo, j0 + m)
        ax = work[0, j0:]
        ay = work[1, j0:]
        az = work[2, j0:]
        lx = work[3, j0:]
        ly = work[4, j0:]
        lz = work[5, j0:]
        ll = work[6, j0:]
        el = work[7, j0:]
        for i in range(P.shape[0]):
            px, py, pz = P[i, 0], P[i, 1], P[i, 2]
            e = Ew[i]
            e1x, e1y, e1z = e[0, 0], e[0, 1], e[0, 2]
            e2x, e2y, e2z = e[1, 0], e[1, 1], e[1, 2]
            e3x, e3y, e3z = e[2, 0], e[2, 1], e[2, 2]
            # vertex pass, A side and (the next panel's A) B side
            for v in range(m + 1):
                rx = px - ax[v]
                ry = py - ay[v]
                rz = pz - az[v]
                h = ry * ry + rz * rz
                inv = _rsqrt(max(rx * rx + h, 1e-30))
                g = (1.0 + rx * inv) / (h + eps2) * _INV4PI
                s = inv * _INV4PI
                t1 = (e1z * ry - e1y * rz) * g
                t2 = (e2z * ry - e2y * rz) * g
                SA[v] = s
                TA1[v] = t1
                TA2[v] = t2
                SB[v] = s
                TB1[v] = t1
                TB2[v] = t2
            if ncomp == 3:
                for v in range(m + 1):
                    rx = px - ax[v]
                    ry = py - ay[v]
                    rz = pz - az[v]
                    h = ry * ry + rz * rz
                    inv = _rsqrt(max(rx * rx + h, 1e-30))
                    g = (1.0 + rx * inv) / (h + eps2) * _INV4PI
                    t3 = (e3z * ry - e3y * rz) * g
                    TA3[v] = t3
                    TB3[v] = t3
            if e_hi > e_lo:
                _legs(
                    (px, py, pz), (ex[e_lo:], ey[e_lo:], ez[e_lo:]), e_hi - e_lo, eps2,
                    (e1y, e1z, e2y, e2z, e3y, e3z), ncomp,
                    (SE[e_lo:], TE1[e_lo:], TE2[e_lo:], TE3[e_lo:]),
                )  # fmt: skip
                for r in range(e_lo, e_hi):
                    k = rptr[r + 1] - j0
                    SB[k] = SE[r]
                    TB1[k] = TE1[r]
                    TB2[k] = TE2[r]
                    TB3[k] = TE3[r]
            w1 = W1[i, j0:]
            w2 = W2[i, j0:]
            w3 = W3[i, j0:]
            if ncomp == 3:
                for k in range(m):
                    r1x = px - ax[k]
                    r1y = py - ay[k]
                    r1z = pz - az[k]
                    cx = ly[k] * r1z - lz[k] * r1y
                    cy = lz[k] * r1x - lx[k] * r1z
                    cz = lx[k] * r1y - ly[k] * r1x
                    den = cx * cx + cy * cy + cz * cz + el[k]
                    lr = lx[k] * r1x + ly[k] * r1y + lz[k] * r1z
                    f = (lr * (SA[k] - SB[k + 1]) + ll[k] * SB[k + 1]) / den
                    w1[k] = (e1x * cx + e1y * cy + e1z * cz) * f + (TB1[k + 1] - TA1[k])
                    w2[k] = (e2x * cx + e2y * cy + e2z * cz) * f + (TB2[k + 1] - TA2[k])
                    w3[k] = (e3x * cx + e3y * cy + e3z * cz) * f + (TB3[k + 1] - TA3[k])
            else:
                for k in range(m):
                    r1x = px - ax[k]
                    r1y = py - ay[k]
                    r1z = pz - az[k]
                    cx = ly[k] * r1z - lz[k] * r1y
                    cy = lz[k] * r1x - lx[k] * r1z
                    cz = lx[k] * r1y - ly[k] * r1x
                    den = cx * cx + cy * cy + cz * cz + el[k]
                    lr = lx[k] * r1x + ly[k] * r1y + lz[k] * r1z
                    f = (lr * (SA[k] - SB[k + 1]) + ll[k] * SB[k + 1]) / den
                    w1[k] = (e1x * cx + e1y * cy + e1z * cz) * f + (TB1[k + 1] - TA1[k])
                    w2[k] = (e2x * cx + e2y * cy + e2z * cz) * f + (TB2[k + 1] - TA2[k])
            # own bound leg: trailing legs only
            k = i - j0
            if 0 <= k < m:
                w1[k] = TB1[k + 1] - TA1[k]
                w2[k] = TB2[k + 1] - TA2[k]
                if ncomp == 3:
                    w3[k] = TB3[k + 1] - TA3[k]
        e_lo = e_hi


@njit(**_FAST, inline="always")
def _dot8(rows, i0, j0, j1, g):
    """g[i0 + t] -= rows[i0 + t, j0:j1] . g[j0:j1] for t < 8 (eight rows in one sweep).

    Sliced so that the loop index is provably non-negative (no wrap-around code).
    """
    r0 = rows[i0, j0:j1]
    r1 = rows[i0 + 1, j0:j1]
    r2 = rows[i0 + 2, j0:j1]
    r3 = rows[i0 + 3, j0:j1]
    r4 = rows[i0 + 4, j0:j1]
    r5 = rows[i0 + 5, j0:j1]
    r6 = rows[i0 + 6, j0:j1]
    r7 = rows[i0 + 7, j0:j1]
    gs = g[j0:j1]
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    s4 = 0.0
    s5 = 0.0
    s6 = 0.0
    s7 = 0.0
    for j in range(gs.shape[0]):
        gj = gs[j]
        s0 += r0[j] * gj
        s1 += r1[j] * gj
        s2 += r2[j] * gj
        s3 += r3[j] * gj
        s4 += r4[j] * gj
        s5 += r5[j] * gj
        s6 += r6[j] * gj
        s7 += r7[j] * gj
    g[i0] -= s0
    g[i0 + 1] -= s1
    g[i0 + 2] -= s2
    g[i0 + 3] -= s3
    g[i0 + 4] -= s4
    g[i0 + 5] -= s5
    g[i0 + 6] -= s6
    g[i0 + 7] -= s7


@njit(**_FAST)
def lu_block_inverses(lu, Df, Db):
    """Inverses of the 8 x 8 diagonal blocks of the triangular factors in ``lu``.

    ``lu`` as in :func:`lattice_solve` (C order, getrf factors of AIC^T in its
    column-major view): Df[b] = inverse of the lower triangle (with diagonal) of
    block b, Db[b] = inverse of its strict upper triangle plus the identity;
    (N // 8, 8, 8) each. With them the blocked triangular solves need no
    divisions and no serial chain inside a block.
    """
    for b in range(lu.shape[0] // 8):
        i0 = 8 * b
        D = Df[b]
        D[:, :] = 0.0
        for c in range(8):  # column c of the inverse: forward substitution on e_c
            D[c, c] = 1.0 / lu[i0 + c, i0 + c]
            for r in range(c + 1, 8):
                s = 0.0
                for k in range(c, r):
                    s += lu[i0 + r, i0 + k] * D[k, c]
                D[r, c] = -s / lu[i0 + r, i0 + r]
        D = Db[b]
        D[:, :] = 0.0
        for c in range(8):  # unit upper: back substitution on e_c
            D[c, c] = 1.0
            for r in range(c - 1, -1, -1):
                s = 0.0
                for k in range(r + 1, c + 1):
                    s += lu[i0 + r, i0 + k] * D[k, c]
                D[r, c] = -s


@njit(**_FAST, inline="always")
def _block8(D, g, i0):
    """g[i0:i0 + 8] = D @ g[i0:i0 + 8] for a dense 8 x 8 D (zeros where triangular)."""
    t0 = g[i0]
    t1 = g[i0 + 1]
    t2 = g[i0 + 2]
    t3 = g[i0 + 3]
    t4 = g[i0 + 4]
    t5 = g[i0 + 5]
    t6 = g[i0 + 6]
    t7 = g[i0 + 7]
    for r in range(8):
        g[i0 + r] = (
            D[r, 0] * t0 + D[r, 1] * t1 + D[r, 2] * t2 + D[r, 3] * t3
            + D[r, 4] * t4 + D[r, 5] * t5 + D[r, 6] * t6 + D[r, 7] * t7
        )  # fmt: skip


@njit(**_FAST)
def aic_to_single(aic, out):
    """out = float32(aic) (same shape, C order); returns the infinity norm of aic."""
    norm = 0.0
    for i in range(aic.shape[0]):
        row = aic[i]
        o = out[i]
        s = 0.0
        for j in range(aic.shape[1]):
            a = row[j]
            o[j] = np.float32(a)
            s += abs(a)
        norm = max(norm, s)
    return norm


@njit(**_FAST)
def _tri(lu, Df, Db, piv, g):
    """g = AIC^-1 g from the getrf factors of AIC^T (see :func:`lattice_solve`)."""
    n = g.shape[0]
    nb = n - n % 8
    # forward: U^T y = b (lower triangle of lu, by rows), blocks of 8
    for i0 in range(0, nb, 8):
        _dot8(lu, i0, 0, i0, g)
        _block8(Df[i0 // 8], g, i0)
    for i in range(nb, n):
        row = lu[i]
        s = 0.0
        for j in range(i):
            s += row[j] * g[j]
        g[i] = (g[i] - s) / row[i]
    # backward: L^T z = y (strict upper triangle, unit diagonal), last rows first
    for i in range(n - 2, nb - 1, -1):
        row = lu[i]
        s = 0.0
        for j in range(i + 1, n):
            s += row[j] * g[j]
        g[i] -= s
    for i0 in range(nb - 8, -1, -8):
        _dot8(lu, i0, i0 + 8, n, g)
        _block8(Db[i0 // 8], g, i0)
    # x = P z
    for i in range(n - 1, -1, -1):
        k = piv[i]
        t = g[i]
        g[i] = g[k]
        g[k] = t


@njit(**_FAST)
def _circulation(C, nrm, vm_C, u, omega, fac, gamma):
    """Right-hand side of eq. 1 and its solution (see :func:`lattice_solve`).

    C, nrm, vm_C (N, 3): control points, normals and their morphing velocities (body
    axes); u: (x, y, z) wind - V_b, m/s; omega: (x, y, z) body rates, rad/s; fac: a
    :class:`~morphgym.aero.records.Factors`; gamma (N,) out. Returns the number of
    refinement steps (0 with double factors), -1 if the refinement did not converge.
    """
    wx, wy, wz = u
    ox, oy, oz = omega
    lu, Df, Db, piv, aic, anorm, vec = fac.lu, fac.Df, fac.Db, fac.piv, fac.aic, fac.anorm, fac.vec
    n = gamma.shape[0]
    mixed = aic.shape[0] == n
    b = vec[0]
    for i in range(n):
        x, y, z = C[i, 0], C[i, 1], C[i, 2]
        ux = wx - (oy * z - oz * y) - vm_C[i, 0]
        uy = wy - (oz * x - ox * z) - vm_C[i, 1]
        uz = wz - (ox * y - oy * x) - vm_C[i, 2]
        g = -(nrm[i, 0] * ux + nrm[i, 1] * uy + nrm[i, 2] * uz)
        gamma[i] = g
        b[i] = g
    _tri(lu, Df, Db, piv, gamma)
    if not mixed:
        return 0
    # single-precision factors: refine against the double AIC until the backward
    # error is at double-precision level (LAPACK dsgesv's test)
    r = vec[1]
    tol = np.sqrt(n) * 2.220446049250313e-16 * anorm
    for it in range(_MAX_REFINE + 1):
        rn = 0.0
        xn = 0.0
        for i in range(n):
            row = aic[i]
            s = 0.0
            for j in range(n):
                s += row[j] * gamma[j]
            d = b[i] - s
            r[i] = d
            rn = max(rn, abs(d))
            xn = max(xn, abs(gamma[i]))
        if rn <= tol * xn:
            return it
        if it == _MAX_REFINE:
            break
        _tri(lu, Df, Db, piv, r)
        for i in range(n):
            gamma[i] += r[i]
    return -1


@njit(**_FAST)
def lattice_circulation(C, nrm, vm_C, V_b, omega_b, wind_b, lu, piv, gamma):
    """Circulations from eq. 1 with double LU factors of AIC^T (standalone kernel).

    Right-hand side ``-n_i . v_air(C_i)``, v_air = wind - V_b - omega x C - v'(C);
    ``lu`` (N, N), C order, the getrf factors of AIC^T in its column-major view,
    ``piv`` their 0-based pivots (as in :func:`lattice_solve`, which the solver
    uses; this one allocates its block inverses). gamma (N,) out.
    """
    n = gamma.shape[0]
    Df = np.empty((n // 8, 8, 8))
    Db = np.empty((n // 8, 8, 8))
    lu_block_inverses(lu, Df, Db)
    wx = wind_b[0] - V_b[0]
    wy = wind_b[1] - V_b[1]
    wz = wind_b[2] - V_b[2]
    fac = Factors(lu, Df, Db, piv, np.empty((0, 0)), 0.0, np.empty((2, n)))
    _circulation(C, nrm, vm_C, (wx, wy, wz), (omega_b[0], omega_b[1], omega_b[2]), fac, gamma)


@njit(**_FAST)
def lattice_solve(mode, lattice, frame, fac, panels, props, vm_C, vm_M, flight, loads):
    """Circulations and loads at cached AIC factors (paper eqs. 1-3, corrected).

    mode 0: solve with the stored induced-velocity matrices W; 1: fill W first
    (:func:`lattice_induced`); 2: fill W only. The loads are the same code in
    every mode. The records (:mod:`morphgym.aero.records`, each the record or its
    fields as a plain tuple): ``lattice`` a Lattice, ``frame`` a WakeFrame (of the
    AIC build), ``fac`` its Factors, ``panels`` the posed Panels, ``props`` their
    PanelProps, ``flight`` the Flight condition, ``loads`` the Loads (out); vm_C,
    vm_M (N, 3) m/s: morphing velocities of the control points and bound midpoints.

    Lattice (wake frame of the AIC build, see :func:`lattice_aic`): bound
    midpoints M_w, vertices V_w, runs rptr/rvtx, core eps; E_b, E_w (N, 3, 3)
    panel bases from :func:`wake_setup`; W (>= ncomp, N, N): W[r, i, j] = e_r(i) .
    v_j(M_i), ncomp = 2 (3 with Prandtl-Glauert); work (23, >= N + 2).

    Circulations: right-hand side ``-n_i . v_air(C_i)``; ``lu`` (N, N), C order,
    holds the LAPACK getrf factors of AIC^T (P L U, column-major view ``lu.T``),
    ``piv`` their 0-based pivots; AIC x = b is U^T y = b, L^T z = y, x = P z.
    Blocks of eight rows share one sweep over the solved part and are finished
    with the inverted diagonal blocks Df, Db (:func:`lu_block_inverses`). With
    single-precision factors (float32 ``lu``) pass the double AIC ``aic`` and
    its infinity norm ``anorm``: the solution is refined (mixed-precision
    iterative refinement, as LAPACK dsgesv) until its backward error is at
    double-precision level; otherwise ``aic`` is (0, 0). vec: (2, N) scratch.
    Returns the number of refinement steps, -1 if the refinement failed (then
    only gamma is meaningful; refactor in double and call again).

    Loads: v_air = wind - V_b - omega x r - v'(r) (body axes); v_loc(M_j) =
    v_air(M_j) + induced (Prandtl-Glauert: its component along d_pg scaled by
    1 + pg_k); F_j = rho Gamma_j v_loc x l_j + 0.5 rho cd0_j area_j |v_air| v_air,
    l_j = B_j - A_j; dp_j = n_j . (KJ part of F_j) / area_j. Out: gamma (N,),
    F_b (N, 3), dp (N,), per-planform force and moment about O Fp_b, Mp_b (P, 3),
    FM_b (2, 3) totals (force, moment).
    """
    lat = Lattice(*lattice)
    frame = WakeFrame(*frame)
    fac = Factors(*fac)
    pan = Panels(*panels)
    props = PanelProps(*props)
    flight = Flight(*flight)
    out = Loads(*loads)
    ncomp, W, E = lat.ncomp, lat.W, frame.E_b
    C, nrm, A, B, M = pan.C_b, pan.n_b, pan.A_b, pan.B_b, pan.M_b
    area, cd0, planform = props.area, props.cd0, props.planform
    V_b, omega_b, wind_b, rho = flight.V_b, flight.omega_b, flight.wind_b, flight.rho
    pg_k, d_pg = flight.pg_k, flight.d_pg
    gamma, F, dp, Fp, Mp, FM = out.gamma, out.F_b, out.dp, out.Fp_b, out.Mp_b, out.FM_b
    n = gamma.shape[0]
    if mode != 0:
        lattice_induced(
            frame.M_w, frame.E_w, ncomp, frame.V_w, lat.rptr, lat.rvtx, lat.eps, W, lat.work
        )
        if mode == 2:
            return 0
    wx = wind_b[0] - V_b[0]
    wy = wind_b[1] - V_b[1]
    wz = wind_b[2] - V_b[2]
    ox, oy, oz = omega_b[0], omega_b[1], omega_b[2]
    status = _circulation(C, nrm, vm_C, (wx, wy, wz), (ox, oy, oz), fac, gamma)
    if status < 0:
        return status
    Fp[:, :] = 0.0
    Mp[:, :] = 0.0
    FM[:, :] = 0.0
    W1 = W[0]
    W2 = W[1]
    W3 = W[ncomp - 1]
    for i in range(n):
        r1 = W1[i]
        r2 = W2[i]
        r3 = W3[i]
        a = 0.0
        b = 0.0
        c = 0.0
        if ncomp == 3:
            for j in range(n):
                g = gamma[j]
                a += r1[j] * g
                b += r2[j] * g
                c += r3[j] * g
        else:
            for j in range(n):
                g = gamma[j]
                a += r1[j] * g
                b += r2[j] * g
        # induced velocity (its part along l only with ncomp = 3; v x l does not need it)
        e = E[i]
        ux = a * e[0, 0] + b * e[1, 0] + c * e[2, 0]
        uy = a * e[0, 1] + b * e[1, 1] + c * e[2, 1]
        uz = a * e[0, 2] + b * e[1, 2] + c * e[2, 2]
        if pg_k != 0.0:
            s = pg_k * (ux * d_pg[0] + uy * d_pg[1] + uz * d_pg[2])
            ux += s * d_pg[0]
            uy += s * d_pg[1]
            uz += s * d_pg[2]
        mx, my, mz = M[i, 0], M[i, 1], M[i, 2]
        vx = wx - (oy * mz - oz * my) - vm_M[i, 0]
        vy = wy - (oz * mx - ox * mz) - vm_M[i, 1]
        vz = wz - (ox * my - oy * mx) - vm_M[i, 2]
        lx = B[i, 0] - A[i, 0]
        ly = B[i, 1] - A[i, 1]
        lz = B[i, 2] - A[i, 2]
        sx = vx + ux
        sy = vy + uy
        sz = vz + uz
        rg = rho * gamma[i]
        kx = rg * (sy * lz - sz * ly)
        ky = rg * (sz * lx - sx * lz)
        kz = rg * (sx * ly - sy * lx)
        dp[i] = (kx * nrm[i, 0] + ky * nrm[i, 1] + kz * nrm[i, 2]) / area[i]
        q = 0.5 * rho * cd0[i] * area[i] * np.sqrt(vx * vx + vy * vy + vz * vz)
        fx = kx + q * vx
        fy = ky + q * vy
        fz = kz + q * vz
        F[i, 0] = fx
        F[i, 1] = fy
        F[i, 2] = fz
        tx = my * fz - mz * fy
        ty = mz * fx - mx * fz
        tz = mx * fy - my * fx
        p = planform[i]
        Fp[p, 0] += fx
        Fp[p, 1] += fy
        Fp[p, 2] += fz
        Mp[p, 0] += tx
        Mp[p, 1] += ty
        Mp[p, 2] += tz
        FM[0, 0] += fx
        FM[0, 1] += fy
        FM[0, 2] += fz
        FM[1, 0] += tx
        FM[1, 1] += ty
        FM[1, 2] += tz
    return status
