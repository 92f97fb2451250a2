"""Rendering of MorphingGullWing-v0: one matplotlib figure per env, artists updated per frame.

The 3D view shows the panels in the current shape, attitude applied (north,
east, up axes centred on O), coloured by the pressure jump of a lattice solve at
the current flight state; the body axes (x red, y green, z blue); an inset with
the ground track and the reference heading; and text with time, roll, heading,
reference heading, airspeed and altitude.
"""

from __future__ import annotations

import math

import numpy as np


class Renderer:
    def __init__(self, aircraft, mesh, human: bool = False):
        import matplotlib

        from morphgym.aero.vlm import VortexLattice
        from morphgym.geometry.kinematics import transform_points

        self.ac = aircraft
        self.human = human
        self._transform = transform_points
        self.vlm = VortexLattice(aircraft, mesh=mesh, wake="body")
        ps = aircraft.panels(mesh)
        self.X0 = ps.corners.reshape(-1, 3)
        self.body = np.repeat(ps.body, 4)
        self.n_panels = ps.n
        self.tree = aircraft.joint_tree()
        if human:
            import matplotlib.pyplot as plt

            plt.ion()
            self.fig = plt.figure(figsize=(6.4, 4.8), dpi=100)
            self._plt = plt
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=(6.4, 4.8), dpi=100)
            FigureCanvasAgg(self.fig)
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.cmap = matplotlib.colormaps["coolwarm"]
        fig = self.fig
        ax = fig.add_axes([0.0, 0.0, 0.72, 1.0], projection="3d")
        b = 0.6 * float(aircraft.reference.b)
        ax.set_xlim(-b, b)
        ax.set_ylim(-b, b)
        ax.set_zlim(-b, b)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_zlabel("up (m)")
        ax.view_init(elev=18, azim=-120)
        self.ax = ax
        self.poly = Poly3DCollection(np.zeros((self.n_panels, 4, 3)), edgecolor="k",
                                     linewidths=0.2)  # fmt: skip
        ax.add_collection3d(self.poly)
        self.axes_lines = [ax.plot([0, 0], [0, 0], [0, 0], color=c, lw=2)[0] for c in "rgb"]
        self.inset = fig.add_axes([0.72, 0.08, 0.26, 0.34])
        self.inset.set_title("ground track", fontsize=8)
        self.inset.tick_params(labelsize=6)
        self.inset.set_aspect("equal", adjustable="datalim")
        (self.track,) = self.inset.plot([], [], "b-", lw=1)
        (self.ref_line,) = self.inset.plot([], [], "r--", lw=0.8)
        self.text = fig.text(0.73, 0.55, "", fontsize=8, family="monospace", va="bottom")

    def _corners(self, q, C_eb):
        self.tree.pose(q)
        X = np.empty_like(self.X0)
        self._transform(self.X0, self.body, self.tree.R, self.tree.t, X)
        Xe = X @ C_eb.T  # body -> NED
        P = np.empty_like(Xe)
        P[:, 0], P[:, 1], P[:, 2] = Xe[:, 1], Xe[:, 0], -Xe[:, 2]  # plot: east, north, up
        return P.reshape(self.n_panels, 4, 3)

    def draw(self, env):
        from morphgym.dynamics.eom import quat_to_dcm

        st = env._state
        C = quat_to_dcm(st.quat_eb)
        wind_b = C.T @ env._wind
        try:
            loads = self.vlm.solve(st.V_b, st.omega_b, q=st.q, p=st.p, wind_b=wind_b)
            dp = loads.dp
        except ValueError:  # no freestream
            dp = np.zeros(self.n_panels)
        lim = max(float(np.max(np.abs(dp))), 1e-9)
        self.poly.set_verts(self._corners(st.q, C))
        self.poly.set_facecolor(self.cmap(0.5 + 0.5 * dp / lim))
        L = 0.5 * float(self.ac.reference.b)
        for k, line in enumerate(self.axes_lines):
            e = C[:, k] * L  # body axis k in NED
            line.set_data_3d([0, e[1]], [0, e[0]], [0, -e[2]])
        k = env._k
        Y = env.record.y[: k + 1]
        north, east = Y[:, 0], Y[:, 1]
        self.track.set_data(east, north)
        psi_ref, _ = env.profile.at(st.t - env._t0)
        r = max(100.0, float(np.ptp(north) + np.ptp(east)) * 0.3)
        self.ref_line.set_data(
            [east[-1], east[-1] + r * math.sin(psi_ref)],
            [north[-1], north[-1] + r * math.cos(psi_ref)],
        )
        self.inset.relim()
        self.inset.autoscale_view()
        phi, th, psi = (math.degrees(a) for a in st.euler)
        v = st.V_b - wind_b
        self.text.set_text(
            f"t       {st.t - env._t0:6.2f} s\n"
            f"roll    {phi:6.1f} deg\n"
            f"pitch   {th:6.1f} deg\n"
            f"heading {psi:6.1f} deg\n"
            f"ref     {math.degrees(psi_ref):6.1f} deg\n"
            f"V       {float(np.linalg.norm(v)):6.1f} m/s\n"
            f"h       {-st.R_e[2]:6.1f} m\n"
            f"|dp|max {lim:6.0f} Pa"
        )
        if self.human:
            self.fig.canvas.draw_idle()
            self._plt.pause(1e-3)
            return None
        self.fig.canvas.draw()
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return buf[:, :, :3].copy()

    def close(self):
        if self.human:
            self._plt.close(self.fig)
        self.fig = None


def render_env(env):
    """``env.render()``: the frame of the env's ``render_mode`` (None, with gymnasium's
    warning, when it has none); the env's Renderer is made on first use."""
    if env.render_mode is None:
        from gymnasium import logger

        logger.warn(
            "render() called without a render_mode; make the env with "
            "render_mode='rgb_array' or 'human'"
        )
        return None
    if env._y is None:
        raise RuntimeError("render() before reset()")
    if env._renderer is None:
        env._renderer = Renderer(env.ac, env.mesh, human=env.render_mode == "human")
    return env._renderer.draw(env)
