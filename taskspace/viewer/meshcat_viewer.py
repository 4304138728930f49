"""Meshcat view of an arm: meshes, target, end-effector trail, desired path, playback.

:class:`MeshcatViewer` starts a meshcat server on the loopback interface (or
attaches to a running one through its ZeroMQ url), draws the arm's visual
geometry with Pinocchio's ``MeshcatVisualizer`` (``package://`` meshes resolved
through ``arm.package_dirs``) or, when the arm has no visual geometry, simple
shapes — a sphere at every joint origin and a cylinder along every link, from
joint i to joint i+1 and from the last joint to the end-effector frame.

Live use: ``simulate(..., viewer=viewer)`` calls :meth:`MeshcatViewer.update` at
every control step; it draws at most ``fps`` frames per wall-clock second and
returns at once otherwise, so the simulation slows down by a small fraction
only (one ``time.perf_counter()`` call per skipped step). A viewer that fails
raises :class:`~taskspace.ViewerError`; ``simulate`` then warns once
(:class:`~taskspace.ViewerWarning`) and goes on without it. The server, the requests and
the dead-or-alive state are :class:`~taskspace.viewer.session.MeshcatSession`'s.
"""

from __future__ import annotations

import time
import warnings
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import as_matrix, as_vector, positive
from ..errors import ParameterError, ViewerError, ViewerWarning
from .jupyter import InlineView, Playback, Recording, in_notebook, play_frames
from .session import MeshcatSession
from .shapes import ArmShapes, camera_position, load_visual_model

if TYPE_CHECKING:
    from pinocchio.visualize import MeshcatVisualizer

    from ..arm import Arm

TARGET_COLOR = 0xE53935
"""Colour of the target marker (red)."""
TRAIL_COLOR = 0x1E88E5
"""Colour of the end-effector trail (blue)."""
PATH_COLOR = 0x43A047
"""Colour of the desired path (green)."""


class MeshcatViewer(MeshcatSession):
    """Show an arm in meshcat (a browser page at :attr:`url`).

    Parameters
    ----------
    arm :
        The :class:`~taskspace.Arm` to draw. Its visual geometry comes from
        ``arm.visual_model`` if set, else from the visual elements of
        ``arm.source_urdf`` (meshes resolved through ``arm.package_dirs``);
        without either, simple shapes are drawn.
    zmq_url :
        ZeroMQ url of a running meshcat server (e.g. ``"tcp://127.0.0.1:6000"``
        from ``meshcat-server``) to attach to. ``None`` starts a private server
        that :meth:`close` stops.
    open :
        Open :attr:`url` in the default web browser.
    host :
        Interface the private server listens on: loopback by default, so only
        this machine sees the scene. ``"0.0.0.0"`` exposes it to the network.
    port :
        Web port of the private server (default: 7000 or the next free one).
    fps :
        Most frames drawn per wall-clock second by :meth:`update` and :meth:`play` [1/s].
    trail_length :
        Number of end-effector positions kept in the trail.
    shapes :
        ``"auto"`` (visual geometry if the arm has any, else simple shapes),
        ``"meshes"`` (visual geometry only) or ``"simple"`` (simple shapes only).
    timeout :
        Longest wait for the server on any request [s]; a server that does not
        answer in time marks the viewer dead (:class:`~taskspace.ViewerError`).
    name :
        Root node of the arm in the meshcat scene tree (default ``arm.name``).

    Raises
    ------
    ViewerError
        The server cannot be started or reached.
    """

    def __init__(
        self,
        arm: Arm,
        zmq_url: str | None = None,
        open: bool = False,
        host: str = "127.0.0.1",
        *,
        port: int | None = None,
        fps: float = 30.0,
        trail_length: int = 500,
        shapes: str = "auto",
        timeout: float = 5.0,
        name: str | None = None,
    ) -> None:
        if shapes not in ("auto", "meshes", "simple"):
            raise ParameterError(f"shapes must be 'auto', 'meshes' or 'simple', got {shapes!r}")
        self.arm = arm
        self.fps = positive("fps", fps)
        self._trail: deque[np.ndarray] = deque(maxlen=max(2, int(trail_length)))
        self._data = arm.model.createData()
        self._last_draw = -np.inf
        self._target: np.ndarray | None = None  # world point [m] of the visible marker
        self._root = f"taskspace/{name or getattr(arm, 'name', 'arm')}"
        self._playback: Playback | None = None
        super().__init__(zmq_url, host, port, timeout)
        try:
            self._load_scene(shapes)
        except ViewerError:
            self.close()
            raise
        if open:
            self._vis.open()

    # -- scene --------------------------------------------------------------------------------

    def _load_scene(self, shapes: str) -> None:
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

        geom = None if shapes == "simple" else load_visual_model(self.arm, shapes == "meshes")
        if geom is None and shapes == "meshes":
            raise ViewerError(f"arm {self._root!r} has no visual geometry (try shapes='auto')")
        self._pin_viz: MeshcatVisualizer | None = None
        self._shapes: ArmShapes | None = None
        self._call("clearing the scene", self._vis[self._root].delete)
        if geom is not None:
            viz = MeshcatVisualizer(self.arm.model, None, geom, data=self._data)
            viz.initViewer(viewer=self._vis)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                self._call("loading the meshes", viz.loadViewerModel, f"{self._root}/model")
            for w in caught:
                if issubclass(w.category, UserWarning):  # pinocchio's "not loaded" notices
                    warnings.warn(f"meshcat viewer: {w.message}", ViewerWarning, stacklevel=3)
            self._pin_viz = viz
        else:
            self._shapes = ArmShapes(self.arm.model, self.arm.ee_id)
            self._call("drawing the arm", self._shapes.load, self._vis[f"{self._root}/shapes"])
        reach = ArmShapes(self.arm.model, self.arm.ee_id).reach
        self._marker_radius = 0.03 * reach
        sphere = mg.Mesh(mg.Sphere(self._marker_radius), mg.MeshLambertMaterial(color=TARGET_COLOR))
        self._call("drawing the target", self._vis[f"{self._root}/target"].set_object, sphere)
        self.set_target(None)
        self.set_camera(camera_position(self.arm.model, self.arm.ee_id, self._data))
        self.display(self.arm.neutral())

    def set_camera(self, position: ArrayLike) -> None:
        """Place the camera at ``position`` [m] (world frame, z up), looking at the world origin.

        meshcat 0.3.2's orbit controls always aim at the world origin (moving
        ``/Cameras/default`` moves the camera, not the point it looks at).
        """
        p = as_vector("position", position, 3)
        # the camera node is y-up: world (x, y, z) is (x, z, -y) there
        node = self._vis["/Cameras/default/rotated/<object>"]
        self._call("moving the camera", node.set_property, "position", [p[0], p[2], -p[1]])

    def display(self, q: ArrayLike) -> None:
        """Show the arm at joint configuration ``q`` (nq,) [rad or m]."""
        q = self.arm.check_q(q)
        pin.forwardKinematics(self.arm.model, self._data, q)
        pin.updateFramePlacements(self.arm.model, self._data)
        if self._pin_viz is not None:
            self._call("moving the arm", self._pin_viz.display)
        elif self._shapes is not None:
            self._call("moving the arm", self._shapes.display, self._data)

    def _ee_point(self) -> np.ndarray:
        """World position [m] of the end-effector frame after :meth:`display`."""
        return np.array(self._data.oMf[self.arm.ee_id].translation)

    def _task_to_point(self, x: np.ndarray, base: np.ndarray) -> np.ndarray:
        """A 3-D world point [m] from task coordinates: position rows replace ``base``'s."""
        p = np.array(base, dtype=float)
        for k, row in enumerate(np.asarray(self.arm.task_rows)[: len(x)]):
            if row < 3:
                p[int(row)] = x[k]
        return p

    def set_target(self, x_des: ArrayLike | None) -> None:
        """Show the target marker at task position ``x_des`` (task_dim,), or hide it (None)."""
        node = self._vis[f"{self._root}/target"]
        if x_des is None:
            self._call("hiding the target", node.set_property, "visible", False)
            self._target = None
            return
        x_des = as_vector("x_des", x_des, self.arm.task_dim)
        point = self._task_to_point(x_des, self._ee_point())
        if self._target is not None and np.array_equal(point, self._target):
            return  # a fixed target costs nothing per frame
        T = np.eye(4)
        T[:3, 3] = point
        self._call("moving the target", node.set_transform, T)
        if self._target is None:
            self._call("showing the target", node.set_property, "visible", True)
        self._target = point

    def _line(self, key: str, points: np.ndarray, color: int) -> None:
        import meshcat.geometry as mg

        node = self._vis[f"{self._root}/{key}"]
        if len(points) < 2:
            self._call(f"clearing the {key}", node.delete)
            return
        geometry = mg.PointsGeometry(np.asarray(points, dtype=np.float32).T)
        line = mg.Line(geometry, mg.LineBasicMaterial(color=color, linewidth=2.0))
        self._call(f"drawing the {key}", node.set_object, line)

    def set_path(self, points: ArrayLike) -> None:
        """Draw the desired path through ``points``: (N, task_dim) task positions or (N, 3) [m].

        Task rows that are not positions (orientation rows, missing axes of an
        ``"xy"`` task) take the end-effector's current world coordinates.
        """
        points = as_matrix("points", points)
        if points.shape[1] == self.arm.task_dim:
            base = self._ee_point()
            points = np.array([self._task_to_point(p, base) for p in points])
        elif points.shape[1] != 3:
            raise ParameterError(
                f"path points must have {self.arm.task_dim} (task) or 3 (world) columns, "
                f"got shape {points.shape}"
            )
        self._line("path", points, PATH_COLOR)

    def clear_trail(self) -> None:
        """Forget and erase the end-effector trail."""
        self._trail.clear()
        self._line("trail", np.zeros((0, 3)), TRAIL_COLOR)

    def _draw(self, q: ArrayLike, x_des: ArrayLike | None) -> None:
        self.display(q)
        self._trail.append(self._ee_point())
        self._line("trail", np.array(self._trail), TRAIL_COLOR)
        if x_des is not None and np.all(np.isfinite(x_des)):
            self.set_target(x_des)
        self._last_draw = time.perf_counter()

    def update(
        self, t: float, q: ArrayLike, x: ArrayLike | None = None, x_des: ArrayLike | None = None
    ) -> bool:
        """Live hook called by ``simulate`` at every control step; draws at most ``fps`` times/s.

        Parameters
        ----------
        t :
            Simulated time [s] (unused for drawing: the rate limit is wall clock).
        q :
            Joint configuration (nq,).
        x :
            Measured task position (task_dim,) (unused: the trail follows the true
            end-effector frame from ``q``).
        x_des :
            Desired task position (task_dim,), shown by the target marker.

        Returns
        -------
        bool
            True if a frame was drawn.

        Raises
        ------
        ViewerError
            The viewer was closed or its server stopped answering.
        """
        self._check_alive()
        if time.perf_counter() - self._last_draw < 1.0 / self.fps:
            return False
        self._draw(q, x_des)
        return True

    def play(
        self,
        result: Recording,
        speed: float = 1.0,
        *,
        path: bool = True,
        block: bool | None = None,
    ) -> Playback:
        """Replay a simulation result at ``speed`` × real time.

        Parameters
        ----------
        result :
            A :class:`~taskspace.Result` or any object with ``t`` (N,) [s] and
            ``q`` (N, nq); ``x_des`` (N, task_dim), if present, is drawn as the
            desired path and the moving target.
        speed :
            Playback rate: 1 is real time, 2 twice as fast, 0.5 slow motion.
        path :
            Draw ``result.x_des`` as the desired path first.
        block :
            Wait until the end (default in a script) or play in a background thread and
            return at once (default inside a Jupyter kernel; :mod:`taskspace.viewer.jupyter`).

        Returns
        -------
        Playback
            ``.done``, ``.wait()``, ``.stop()``; a new ``play`` stops the previous one.
        """
        speed = positive("speed", speed)
        t = as_vector("result.t", result.t)
        q = as_matrix("result.q", result.q, cols=self.arm.nq, rows=len(t))
        x_des = getattr(result, "x_des", None)
        if x_des is not None:
            x_des = as_matrix("result.x_des", x_des, rows=len(t))
        if self._playback is not None:
            self._playback.stop()
        self.clear_trail()
        if path and x_des is not None and np.isfinite(x_des).all():
            self.display(q[0])
            self.set_path(x_des)
        self._playback = Playback(play_frames(self, t, q, x_des, speed))
        background = in_notebook() if block is None else not block
        return self._playback.start() if background else self._playback.run_here()

    def jupyter_cell(self, height: int = 400) -> InlineView:
        """The scene inline in a Jupyter notebook (an ``<iframe>`` of :attr:`url`)."""
        return InlineView(self.url, height)

    def _repr_html_(self) -> str:
        return self.jupyter_cell()._repr_html_()

    def close(self) -> None:
        """Stop a playback, close the connection and stop the private server (idempotent)."""
        if self._playback is not None:
            self._playback.stop()
        super().close()

    def __enter__(self) -> MeshcatViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "alive" if self.alive else f"dead: {self._dead}"
        return f"MeshcatViewer({self._root!r}, url={self.url!r}, {state})"
