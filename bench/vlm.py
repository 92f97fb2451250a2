"""Vortex-lattice benchmark: morphgym's solver against AeroSandbox, one core.

    python bench/vlm.py [--json FILE] [--quick] [--rounds R]

AR 8 rectangular wing (span 8 m, chord 1 m), uniform mesh, at two sizes: 20 x 6
and 100 x 8 panels per semispan (240 and 1600 panels). Timed with
``time.perf_counter`` after warm-up (numba compilation excluded):

(a) full solve: geometry re-posed, AIC, LU, circulations, loads; a new angle of
    attack each call, trailing legs along the freestream (so the matrices must
    be rebuilt); with the breakdown AIC / LU / induced-velocity matrices;
(b) AIC assembly alone (the influence kernel), in ns per influence entry (N^2);
(c) cached re-solve: same shape and wake direction (airspeed scaled by powers
    of two, exactly), new airspeed magnitude and body rates: right-hand side,
    back-substitution and loads only;
(d) the public call ``wind_tunnel(aircraft, FlowCondition(airspeed=...,
    alpha_deg=...), wake="freestream")``, a new angle of attack each call (so
    a new wake direction: AIC, LU and induced velocities rebuilt), with its mesh and
    posed lattice from wind_tunnel's cache (same shape), everything included:
    argument checks, coefficients, per-planform loads, posed corners;
(e) the same public call with ``wake="body"`` in an alpha sweep at one shape
    (the factored lattice reused: a cached re-solve plus the call's overhead);
(f) AeroSandbox's ``VortexLatticeMethod`` (construction + ``run()``) on the
    same wing and mesh, trailing legs along the freestream, when importable,
    at the process defaults and on one BLAS thread (threadpoolctl; BLAS threads
    cost it up to several times on this machine): its CL is checked against
    ours, and the speed ratios of (a) and (d) against the faster of its two
    settings printed (and of (d) against its defaults).

The measurements run in R interleaved rounds (ours, then AeroSandbox, per mesh)
and each figure is the best (and the median) over all rounds, so that a burst
of load from other processes does not bias the ratio. No thread settings: the
process runs with the BLAS/OpenMP defaults a user gets (morphgym's solver limits
its own LU factorization to one BLAS thread, ``VortexLattice.blas_threads``).
With ``--json FILE`` the figures are written to FILE (speedup keys null without
AeroSandbox).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scipy.linalg.lapack import dgetrf, sgetrf  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from morphgym import Aircraft, FlowCondition, VortexLattice  # noqa: E402
from morphgym.aero import kernels as K  # noqa: E402
from morphgym.aero.tunnel import body_velocity, lattice_cache_info, wind_tunnel  # noqa: E402
from morphgym.aero.vlm import blas_threads  # noqa: E402

SPAN, CHORD = 8.0, 1.0
AIRSPEED = 30.0
ALPHA_DEG = 5.0
CL_TOL = 1e-3  # relative CL agreement with AeroSandbox (different vortex cores)
MESHES = {240: (20, 6), 1600: (100, 8)}  # panels: (spanwise per semispan, chordwise)


def samples(fn, n: int, warmup: int = 1) -> list[float]:
    """Wall times (s) of n calls of fn() after warm-up."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return ts


def wing(n_span: int, n_chord: int) -> Aircraft:
    return Aircraft.simple_wing(
        span=SPAN, root_chord=CHORD, tip_chord=CHORD, n_span=n_span, n_chord=n_chord
    )


class Ours:
    """morphgym on one mesh: CL once, timing samples per round."""

    def __init__(self, n_span: int, n_chord: int):
        self.ac = wing(n_span, n_chord)
        self.vl = VortexLattice(self.ac, wake="freestream")
        res = wind_tunnel(
            self.ac,
            FlowCondition(airspeed=AIRSPEED, alpha_deg=ALPHA_DEG),
            wake="freestream",
            vlm=self.vl,
        )
        self.n = self.vl.n
        self.CL = res.CL
        self.CL_body = wind_tunnel(
            self.ac, FlowCondition(airspeed=AIRSPEED, alpha_deg=ALPHA_DEG), wake="body"
        ).CL
        self.mixed = self.n >= self.vl.mixed_min_n
        self.t = {
            k: [] for k in ("full", "aic", "lu", "copy", "induced", "cached", "public", "body")
        }
        self.k = 0

    def round(self, reps: dict) -> None:
        vl, q0, zero3 = self.vl, self.ac.q_reference, np.zeros(3)

        # (a) full solve: re-pose + rebuild (new alpha each call)
        def full():
            self.k += 1
            alpha = math.radians(ALPHA_DEG + 1e-3 * (self.k % 101))
            vl._q_geom = None  # force the geometry update too
            vl.solve(body_velocity(AIRSPEED, alpha, 0.0), zero3, q=q0)

        b0 = vl.n_matrix_builds
        self.t["full"] += samples(full, reps["full"], warmup=2)
        assert vl.n_matrix_builds - b0 == reps["full"] + 2, "full solve did not rebuild"

        # (b) AIC assembly alone, on the wake-frame buffers of the last build
        fr = vl._frame

        def aic():
            K.lattice_aic(fr.C_w, fr.n_w, fr.V_w, vl._rptr, vl._rvtx, vl.core, vl._aic, vl._work)

        self.t["aic"] += samples(aic, reps["aic"])

        # breakdown: the factorization the solver uses (float64 getrf, or float32 getrf
        # for mixed-precision refinement from VortexLattice.mixed_min_n panels on) ...
        a0 = vl._aic.copy()
        buf = np.empty(a0.shape, dtype=np.float32 if self.mixed else np.float64)

        def lu():
            with blas_threads(vl.blas_threads):  # as the solver factors
                if self.mixed:
                    K.aic_to_single(a0, buf)
                    sgetrf(buf.T, overwrite_a=1)
                else:
                    buf[:] = a0
                    dgetrf(buf.T, overwrite_a=1)

        def copy():
            with blas_threads(vl.blas_threads):
                if not self.mixed:
                    buf[:] = a0

        self.t["lu"] += samples(lu, reps["aic"])
        self.t["copy"] += samples(copy, reps["aic"])

        # ... and the induced-velocity matrices at the bound midpoints
        def induced():
            K.lattice_induced(
                fr.M_w, fr.E_w, vl._lat.ncomp, fr.V_w, vl._rptr, vl._rvtx, vl.core, vl._W, vl._work
            )

        self.t["induced"] += samples(induced, reps["aic"])
        vl._d_mat = None  # buffers reused above: force a rebuild

        # (c) cached re-solve: same direction (airspeed scaled by powers of two), new
        # airspeed magnitude and body rates
        V0 = body_velocity(AIRSPEED, math.radians(ALPHA_DEG), 0.0)
        vl.solve(V0, zero3)
        rates = [np.array([0.1 * i, -0.05 * i, 0.02 * i]) for i in range(7)]
        j = [0]

        def cached():
            j[0] += 1
            vl.solve(V0 * 2.0 ** (j[0] % 3 - 1), rates[j[0] % 7])

        b0 = vl.n_matrix_builds
        self.t["cached"] += samples(cached, reps["cached"], warmup=3)
        assert vl.n_matrix_builds == b0, "cached re-solve rebuilt the matrices"

        # (d) the public call, new wake direction each call (mesh and pose from the cache)
        ac = self.ac

        def public():
            self.k += 1
            wind_tunnel(
                ac,
                FlowCondition(airspeed=AIRSPEED, alpha_deg=ALPHA_DEG + 1e-3 * (self.k % 101)),
                wake="freestream",
            )

        i0 = lattice_cache_info()
        self.t["public"] += samples(public, reps["full"], warmup=2)
        i1 = lattice_cache_info()
        assert i1["misses"] - i0["misses"] <= 1, "the public call missed the lattice cache"

        # (e) the public call in an alpha sweep with body-fixed legs: factors reused
        def body():
            self.k += 1
            wind_tunnel(
                ac,
                FlowCondition(airspeed=AIRSPEED, alpha_deg=ALPHA_DEG + 1e-3 * (self.k % 101)),
                wake="body",
            )

        self.t["body"] += samples(body, reps["cached"], warmup=2)

    def figures(self) -> dict:
        t = self.t
        best = {k: min(v) for k, v in t.items()}
        return {
            "n": self.n,
            "CL": self.CL,
            "CL_body_legs": self.CL_body,
            "full_solve_ms": 1e3 * best["full"],
            "full_solve_ms_median": 1e3 * statistics.median(t["full"]),
            "aic_ms": 1e3 * best["aic"],
            "aic_ns_per_entry": 1e9 * best["aic"] / self.n**2,
            "lu_ms": 1e3 * max(best["lu"] - best["copy"], 0.0),
            "lu_kind": "float32 + refinement" if self.mixed else "float64",
            "induced_ms": 1e3 * best["induced"],
            "cached_resolve_us": 1e6 * best["cached"],
            "cached_resolve_us_median": 1e6 * statistics.median(t["cached"]),
            "public_ms": 1e3 * best["public"],
            "public_ms_median": 1e3 * statistics.median(t["public"]),
            "public_body_us": 1e6 * best["body"],
            "public_body_us_median": 1e6 * statistics.median(t["body"]),
        }


class Theirs:
    """AeroSandbox's VortexLatticeMethod on the same wing and mesh (None if absent)."""

    def __init__(self, n_span: int, n_chord: int):
        import aerosandbox as asb
        import aerosandbox.numpy as anp

        af = asb.Airfoil("naca0012")  # symmetric: a flat camber line, as ours
        w = asb.Wing(
            name="wing",
            symmetric=True,
            xsecs=[
                asb.WingXSec(xyz_le=[0.0, 0.0, 0.0], chord=CHORD, airfoil=af),
                asb.WingXSec(xyz_le=[0.0, SPAN / 2, 0.0], chord=CHORD, airfoil=af),
            ],
        )
        plane = asb.Airplane(name="ar8", wings=[w], xyz_ref=[0.0, 0.0, 0.0])
        op = asb.OperatingPoint(velocity=AIRSPEED, alpha=ALPHA_DEG)
        self.version = asb.__version__
        self.t = []  # process defaults (BLAS threads as the user has them)
        self.t1 = []  # one BLAS thread (threadpoolctl): AeroSandbox's faster setting here
        self.res = {}

        def run():
            vlm = asb.VortexLatticeMethod(
                airplane=plane,
                op_point=op,
                spanwise_resolution=n_span,
                spanwise_spacing_function=anp.linspace,
                chordwise_resolution=n_chord,
                chordwise_spacing_function=anp.linspace,
                align_trailing_vortices_with_wind=True,
            )
            self.res["out"] = vlm.run()
            self.res["n"] = len(vlm.areas)

        self.run = run

    def round(self, reps: int) -> None:
        self.t += samples(self.run, reps)
        with threadpool_limits(limits=1):
            self.t1 += samples(self.run, reps)

    def figures(self) -> dict:
        best = min(min(self.t), min(self.t1))
        return {
            "version": self.version,
            "n": self.res["n"],
            "CL": float(self.res["out"]["CL"]),
            "ms": 1e3 * min(self.t),
            "ms_median": 1e3 * statistics.median(self.t),
            "ms_1thread": 1e3 * min(self.t1),
            "ms_1thread_median": 1e3 * statistics.median(self.t1),
            "ms_best": 1e3 * best,
        }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="FILE", help="write the figures to FILE")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 3)")
    args = ap.parse_args(argv)
    q = args.quick
    rounds = args.rounds if args.rounds is not None else (1 if q else 3)
    if rounds < 1:
        ap.error("--rounds must be >= 1")
    reps = {
        240: {"full": 20 if q else 100, "aic": 20 if q else 100, "cached": 200 if q else 1000},
        1600: {"full": 3 if q else 6, "aic": 3 if q else 6, "cached": 5 if q else 10},
    }
    asb_reps = {240: 3 if q else 5, 1600: 1 if q else 2}

    ours = {n: Ours(ns, nc) for n, (ns, nc) in MESHES.items()}
    for n, o in ours.items():
        assert o.n == n, (o.n, n)
    try:
        theirs = {n: Theirs(ns, nc) for n, (ns, nc) in MESHES.items()}
    except ImportError:
        theirs = None
    for _ in range(rounds):
        for n in MESHES:
            ours[n].round(reps[n])
            if theirs is not None:
                theirs[n].round(asb_reps[n])
    fo = {n: o.figures() for n, o in ours.items()}
    ft = {n: (None if theirs is None else theirs[n].figures()) for n in MESHES}

    print(f"morphgym vortex lattice, AR {SPAN**2 / (SPAN * CHORD):g} rectangular wing,", end=" ")
    print(f"alpha {ALPHA_DEG:g} deg, one core ({platform.processor() or platform.machine()})")
    print(f"times: best over {rounds} interleaved round(s) after warm-up (median in brackets)\n")
    hdr = f"{'':36s}{'240 panels':>22s}{'1600 panels':>22s}"
    print(hdr)
    print("-" * len(hdr))

    def row(label, key, fmt, unit, med=None, src=fo):
        cells = []
        for n in MESHES:
            d = src[n]
            if d is None or d.get(key) is None:
                cells.append(f"{'n/a':>22s}")
                continue
            s = fmt.format(d[key]) + unit
            if med is not None:
                s += " [" + fmt.format(d[med]) + "]"
            cells.append(f"{s:>22s}")
        print(f"{label:36s}" + "".join(cells))

    row("CL (freestream legs)", "CL", "{:.5f}", "")
    row("CL (body legs)", "CL_body_legs", "{:.5f}", "")
    row("(a) full solve", "full_solve_ms", "{:.3f}", " ms", "full_solve_ms_median")
    row("    of which AIC assembly", "aic_ms", "{:.3f}", " ms")
    row("    of which LU factorization", "lu_ms", "{:.3f}", " ms")
    row("      (precision)", "lu_kind", "{}", "")
    row("    of which induced-velocity matrices", "induced_ms", "{:.3f}", " ms")
    row("(b) AIC assembly per entry", "aic_ns_per_entry", "{:.2f}", " ns")
    row("(c) cached re-solve", "cached_resolve_us", "{:.1f}", " us", "cached_resolve_us_median")
    row("(d) wind_tunnel(), new alpha", "public_ms", "{:.3f}", " ms", "public_ms_median")
    row("(e) wind_tunnel(), body legs", "public_body_us", "{:.1f}", " us", "public_body_us_median")
    if theirs is not None:
        row(f"AeroSandbox {ft[240]['version']} CL", "CL", "{:.5f}", "", src=ft)
        row("AeroSandbox VLM (build + run)", "ms", "{:.2f}", " ms", "ms_median", src=ft)
        row("  same, one BLAS thread", "ms_1thread", "{:.2f}", " ms", "ms_1thread_median", src=ft)
        # against AeroSandbox's faster setting of the two (its BLAS threads can cost it a lot)
        ratio = {n: ft[n]["ms_best"] / fo[n]["full_solve_ms"] for n in MESHES}
        ratio_pub = {n: ft[n]["ms_best"] / fo[n]["public_ms"] for n in MESHES}
        ratio_def = {n: ft[n]["ms"] / fo[n]["public_ms"] for n in MESHES}
        cl_err = {n: abs(fo[n]["CL"] / ft[n]["CL"] - 1.0) for n in MESHES}
        print(f"{'CL relative difference':36s}" + "".join(f"{cl_err[n]:>22.1e}" for n in MESHES))
        print(f"{'speed ratio (full solve)':36s}" + "".join(f"{ratio[n]:>21.1f}x" for n in MESHES))
        print(
            f"{'speed ratio (public calls)':36s}"
            + "".join(f"{ratio_pub[n]:>21.1f}x" for n in MESHES)
        )
        print(
            f"{'  (AeroSandbox at its defaults)':36s}"
            + "".join(f"{ratio_def[n]:>21.1f}x" for n in MESHES)
        )
        print("speed ratios against AeroSandbox's faster setting of the two")
        for n in MESHES:
            if not cl_err[n] < CL_TOL:
                print(f"WARNING: CL disagrees with AeroSandbox at {n} panels: {cl_err[n]:.2e}")
    else:
        ratio = {n: None for n in MESHES}
        ratio_pub = {n: None for n in MESHES}
        ratio_def = {n: None for n in MESHES}
        print("AeroSandbox not importable: no comparison")

    if args.json:
        fig = {
            "speedup_vs_aerosandbox_240": ratio[240],
            "speedup_vs_aerosandbox_1600": ratio[1600],
            "speedup_public_vs_aerosandbox_240": ratio_pub[240],
            "speedup_public_vs_aerosandbox_1600": ratio_pub[1600],
            "speedup_public_vs_aerosandbox_defaults_240": ratio_def[240],
            "speedup_public_vs_aerosandbox_defaults_1600": ratio_def[1600],
            "aic_ns_per_entry": max(fo[n]["aic_ns_per_entry"] for n in MESHES),
            "cached_resolve_us_240": fo[240]["cached_resolve_us"],
        }
        for n in MESHES:
            o = fo[n]
            for key in (
                "full_solve_ms",
                "full_solve_ms_median",
                "aic_ms",
                "aic_ns_per_entry",
                "lu_ms",
                "lu_kind",
                "induced_ms",
                "cached_resolve_us",
                "cached_resolve_us_median",
                "public_ms",
                "public_ms_median",
                "public_body_us",
                "public_body_us_median",
                "CL",
                "CL_body_legs",
            ):
                fig[f"{key}_{n}"] = o[key]
            t = ft[n]
            fig[f"asb_ms_{n}"] = None if t is None else t["ms"]
            fig[f"asb_ms_median_{n}"] = None if t is None else t["ms_median"]
            fig[f"asb_ms_1thread_{n}"] = None if t is None else t["ms_1thread"]
            fig[f"asb_ms_1thread_median_{n}"] = None if t is None else t["ms_1thread_median"]
            fig[f"asb_CL_{n}"] = None if t is None else t["CL"]
        fig["aerosandbox_version"] = None if theirs is None else ft[240]["version"]
        fig["rounds"] = rounds
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(fig, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
