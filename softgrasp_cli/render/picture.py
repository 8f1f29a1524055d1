"""The picture of a grasp (``softgrasp render -o grasp.png``), drawn with matplotlib's Agg.

Top row: an overview and the view from each finger along its pressing direction: the object
shaded, the cluster faces yellow, the contact area red, each pad's outline, the centres of
pressure and (overview) the worst gravity direction through the centre of mass. Bottom row:
each pad's pressure map in its own plane (docs/output.md, "Pictures").
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")  # headless; no window is ever opened

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch as Swatch  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from . import layers, view  # noqa: E402

#: Colours (RGB) of the object, its cluster and the contact area (the paper's), the
#: background, the pads, the centres of pressure and the gravity arrow.
COLOURS = {
    "object": (0.72, 0.72, 0.75), "cluster": (1.0, 0.85, 0.0), "contact": (1.0, 0.0, 0.0),
    "background": (1.0, 1.0, 1.0), "pad": (0.1, 0.2, 0.8), "cop": (0.0, 0.0, 0.0),
    "gravity": (0.0, 0.45, 0.0),
}

#: Size of each panel, inches, and the resolution, dots per inch.
PANEL = 3.0
DPI = 100

#: A finger's view shows this many pad radii about its centre of pressure.
FINGER_VIEW_PADS = 3.0


@dataclass(frozen=True, slots=True)
class View:
    """A drawn view: its camera and where its picture coordinates land in the image.

    Attributes
    ----------
    name : str
    camera : Camera
    to_pixels : (3, 3) float
        Affine map of ``(u, v, 1)`` (``camera.project``) to ``(column, row from the
        bottom, 1)`` of the image.
    """

    name: str
    camera: view.Camera
    to_pixels: np.ndarray


@dataclass(frozen=True, slots=True)
class Picture:
    """What ``draw`` made: the figure's views and its size in pixels ``(height, width)``."""

    views: tuple[View, ...]
    shape: tuple[int, int]

    def pixels(self, name: str, points) -> np.ndarray:
        """(n, 2) ``(row, column)`` of the image (from the top) where points (n, 3) land in
        view ``name``."""
        v = next(v for v in self.views if v.name == name)
        uv = v.camera.project(np.atleast_2d(points))
        xy = np.c_[uv, np.ones(len(uv))] @ v.to_pixels.T
        return np.stack([self.shape[0] - xy[:, 1], xy[:, 0]], axis=1)

    def region(self, name: str) -> tuple[slice, slice]:
        """The rows and columns of the image that view ``name`` covers."""
        v = next(v for v in self.views if v.name == name)
        h = v.camera.half_width
        corners = np.c_[[[-h, -h], [h, h]], np.ones(2)] @ v.to_pixels.T
        (c0, c1), (y0, y1) = np.sort(corners[:, 0]), np.sort(corners[:, 1])
        rows = slice(int(np.floor(self.shape[0] - y1)), int(np.ceil(self.shape[0] - y0)))
        return rows, slice(int(np.floor(c0)), int(np.ceil(c1)))


def cameras(contact) -> list:
    """``(name, camera)`` of the overview and of each finger's view."""
    mesh = contact.scene.mesh
    fingers = contact.fingers
    n1 = fingers[0].normal if fingers else np.array([1.0, 0.0, 0.0])
    # oblique: along the first finger's pressing direction, from above and to its side
    side = np.cross(n1, (0.0, 0.0, 1.0))
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-3 else np.array([0.0, 1.0, 0.0])
    oblique = 0.8 * n1 + 0.5 * side + np.array([0.0, 0.0, -0.45])
    out = [("overview", view.look_along(oblique, mesh.center, 1.05 * mesh.radius))]
    for k, finger in enumerate(fingers, start=1):
        p = finger.patch
        r = layers.pad_radius(p)
        centre = p.cop if p.in_contact else p.origin
        half = min(FINGER_VIEW_PADS * r, 1.05 * mesh.radius) if r > 0 else mesh.radius
        # up along t2: the picture is the pressure map below it, seen from the finger
        up = p.frame[2] if p.frame is not None else (0.0, 0.0, 1.0)
        out.append((f"finger {k}", view.look_along(finger.normal, centre, half, up_hint=up)))
    return out


def draw(contact, path, *, dpi: int = DPI) -> Picture:
    """Draw a grasp's picture into ``path`` (a file name or a binary file) as PNG."""
    fingers = contact.fingers
    named = cameras(contact)
    ncols = max(len(named), 1)
    rows = 2 if fingers else 1
    fig = Figure(figsize=(PANEL * ncols, PANEL * rows + 0.5), dpi=dpi, facecolor=COLOURS["background"])
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(rows, ncols, left=0.02, right=0.98, bottom=0.09, top=0.86, hspace=0.3, wspace=0.25)
    shape = layers.surface(contact.scene.mesh, fingers)
    polygons = [layers.contact_polygons(f.patch) for f in fingers]
    axes = []
    for col, (name, camera) in enumerate(named):
        ax = fig.add_subplot(grid[0, col])
        _view(ax, camera, shape, polygons, contact, None if col == 0 else col - 1)
        ax.set_title(name, fontsize=9)
        axes.append((name, camera, ax))
    for k, finger in enumerate(fingers):
        _pressure_map(fig, fig.add_subplot(grid[1, k]), finger, contact.stiffness, k + 1)
    _header(fig, contact)
    fig.canvas.draw()  # the aspect is set at drawing: the axes' maps are final only now
    views = tuple(View(name, camera, ax.transData.get_matrix().copy()) for name, camera, ax in axes)
    width, height = fig.canvas.get_width_height()
    fig.savefig(path, format="png", dpi=dpi, facecolor=COLOURS["background"])
    return Picture(views, (height, width))


def _view(ax, camera, shape, polygons, contact, finger: int | None) -> None:
    """One view: every finger's marks in the overview (``finger`` None), its own in a finger's."""
    h = camera.half_width
    ax.set_xlim(-h, h)
    ax.set_ylim(-h, h)
    ax.set_aspect("equal")
    ax.set_axis_off()
    tri = shape.vertices[shape.faces]
    uv = camera.project(tri)
    # a closed surface hides its back faces; simplified faces may be turned over: all drawn
    facing = (shape.normals @ camera.direction < 0.0) | (shape.source < 0)
    inside = (uv.min(axis=1) <= 1.05 * h).all(axis=1) & (uv.max(axis=1) >= -1.05 * h).all(axis=1)
    drawn = np.flatnonzero(facing & inside)
    depth = camera.depth(tri[drawn]).mean(axis=1)
    base = np.array([COLOURS["object"], COLOURS["cluster"], COLOURS["contact"]])
    # contact faces are drawn as cluster: the red is the contact area itself, on top of them
    colours = base[np.minimum(shape.kinds[drawn], layers.CLUSTER)] * view.shade(shape.normals[drawn], camera)[:, None]
    verts = list(uv[drawn])
    keys = list(depth)
    fills = list(colours)
    order_of = {s: depth[i] for i, s in enumerate(shape.source[drawn]) if s >= 0}
    for pieces, parents in polygons:
        for poly, face in zip(pieces, parents):
            if face not in order_of:
                continue  # on a face turned away, or outside the view
            verts.append(camera.project(poly))
            keys.append(order_of[face] - 1e-9 * h)  # just after its own face
            fills.append(np.array(COLOURS["contact"]) * view.shade(contact.scene.mesh.face_normals[face], camera))
    order = np.argsort(-np.asarray(keys), kind="stable")  # far to near: nearer faces paint over
    ax.add_collection(PolyCollection([verts[i] for i in order], facecolors=[fills[i] for i in order],
                                     edgecolors="none", antialiased=False))
    # the overview marks the pads it sees from behind their fingers: the others are hidden
    mine = ([f for f in contact.fingers if f.normal @ camera.direction > 0.0] if finger is None
            else contact.fingers[finger:finger + 1])
    outlines = [camera.project(o) for f in mine for o in layers.pad_outlines(f.patch)]
    if outlines:
        ax.add_collection(LineCollection(outlines, colors=[COLOURS["pad"]], linewidths=1.0))
    cops = [f.patch.cop for f in mine if f.patch.in_contact]
    if cops:
        p = camera.project(np.array(cops))
        ax.plot(p[:, 0], p[:, 1], "o", ms=4, mfc=COLOURS["cop"], mec="white", mew=0.8)
    worst = contact.record.worst_gravity
    if finger is None and worst is not None:
        g = np.asarray(worst, float)
        com = contact.scene.center_of_mass
        length = 0.6 * contact.scene.mesh.radius
        tail, head = camera.project(np.array([com - 0.5 * length * g, com + 0.5 * length * g]))
        ax.annotate("", xy=head, xytext=tail,
                    arrowprops=dict(arrowstyle="-|>", color=COLOURS["gravity"], lw=2.0, mutation_scale=14))


def _pressure_map(fig, ax, finger, stiffness, k: int) -> None:
    """Pressure over the pad in its own plane: exact (``u`` is affine on each piece, as
    Gouraud shading interpolates)."""
    p = finger.patch
    scale = stiffness if stiffness is not None else 1.0
    what = "k u (Pa)" if stiffness is not None else "u (m)"
    ax.set_aspect("equal")
    ax.invert_xaxis()  # seen from the finger, as the view above it
    ax.set_xlabel("t1 (mm), seen from the finger", fontsize=8)
    ax.set_ylabel("t2 (mm)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(f"finger {k}: pressure {what}", fontsize=9)
    if p.pad is not None:
        for piece in p.pad.pieces:
            q = np.vstack([piece, piece[:1]]) * 1e3
            ax.plot(q[:, 0], q[:, 1], color=COLOURS["pad"], lw=1.0)
    if p.pieces is None:
        ax.text(0.5, 0.5, "no contact", transform=ax.transAxes, ha="center", va="center")
        return
    points, values, triangles = [], [], []
    start = 0
    for poly, count, (a, b, c) in zip(p.pieces.polygons, p.pieces.counts, p.pieces.u):
        xy = poly[:count]
        points.append(xy)
        values.append(np.maximum(a + b * xy[:, 0] + c * xy[:, 1], 0.0) * scale)
        triangles.extend((start, start + j, start + j + 1) for j in range(1, count - 1))
        start += count
    xy = np.vstack(points) * 1e3
    mesh = Triangulation(xy[:, 0], xy[:, 1], np.array(triangles))
    image = ax.tripcolor(mesh, np.concatenate(values), shading="gouraud", cmap="inferno", vmin=0.0)
    bar = fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04)
    bar.set_label(what, fontsize=8)
    bar.ax.tick_params(labelsize=7)
    if p.in_contact:
        n, t1, t2 = p.frame
        d = p.cop - p.origin
        ax.plot([d @ t1 * 1e3], [d @ t2 * 1e3], "o", ms=4, mfc=COLOURS["cop"], mec="white", mew=0.8)


def _header(fig, contact) -> None:
    r = contact.record
    line = f"{r.id}   {r.status.value}"
    if r.q is not None and r.mg is not None:
        line += f"   q = {r.q:.3g} N   mg = {r.mg:.3g} N"
    fig.text(0.02, 0.965, line, fontsize=10, va="top")
    if r.reason:
        fig.text(0.02, 0.925, r.reason, fontsize=7, va="top")
    handles = [Swatch(color=COLOURS["cluster"], label="cluster"), Swatch(color=COLOURS["contact"], label="contact"),
               Line2D([], [], color=COLOURS["pad"], label="pad outline"),
               Line2D([], [], ls="", marker="o", mfc=COLOURS["cop"], mec="white", label="centre of pressure"),
               Line2D([], [], color=COLOURS["gravity"], lw=2, label="worst gravity (through the centre of mass)")]
    fig.legend(handles=handles, loc="upper right", ncol=3, fontsize=7, frameon=False, bbox_to_anchor=(0.99, 0.99))
