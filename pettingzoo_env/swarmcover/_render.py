"""numpy-only renderer: the coverage map shaded by quality, footprints, drones and trails."""

from __future__ import annotations

import collections

import numpy as np

#: Positions a drone's trail keeps (the oldest drop out).
MAX_TRAIL = 5000

# A perceptual ramp (dark blue → teal → yellow) for quality in [0, 1].
_RAMP = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=np.float32
)
_UNCOVERED = np.array([40, 40, 46], dtype=np.uint8)
_LEADER = np.array([230, 57, 70], dtype=np.uint8)
_FOLLOWER = np.array([255, 159, 28], dtype=np.uint8)
_FOOTPRINT = np.array([240, 240, 240], dtype=np.uint8)
_TRAIL = np.array([160, 200, 255], dtype=np.uint8)
_OUTSIDE = np.array([18, 18, 22], dtype=np.uint8)
_HOLE = np.array([52, 84, 120], dtype=np.uint8)
_NO_FLY = np.array([150, 40, 48], dtype=np.uint8)
_BUILDING_LOW = np.array([150, 150, 150], dtype=np.float32)
_BUILDING_HIGH = np.array([60, 60, 60], dtype=np.float32)


def polygon_mask(poly, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Even–odd point-in-polygon for the points (xs, ys) (same shape), vectorised over points."""
    p = np.asarray(poly, dtype=np.float64)
    inside = np.zeros(xs.shape, dtype=bool)
    for (x0, y0), (x1, y1) in zip(p, np.roll(p, -1, axis=0)):
        crosses = (y0 > ys) != (y1 > ys)
        if not crosses.any():
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (ys - y0) / (y1 - y0) * (x1 - x0)
        inside ^= crosses & (xs < xc)
    return inside


def map_layer(geometry: dict, width_px: int, height_px: int, w_m: float, h_m: float, z_max_m: float = 15.0):
    """(colour image, mask) of the map at pixel centres (row 0 north): outside the outline,
    holes (even–odd, so islands stay clear) and no-fly zones are in the mask; buildings are
    coloured by height (darker = taller, up to ``z_max_m``) but not masked."""
    xs = (np.arange(width_px) + 0.5) * (w_m / width_px)
    ys = h_m - (np.arange(height_px) + 0.5) * (h_m / height_px)
    X, Y = np.meshgrid(xs, ys)
    img = np.zeros((height_px, width_px, 3), dtype=np.uint8)
    mask = ~polygon_mask(geometry["outline"], X, Y)
    img[mask] = _OUTSIDE
    water = np.zeros_like(mask)
    for hole in geometry["holes"]:
        water ^= polygon_mask(hole, X, Y)
    img[water] = _HOLE
    mask |= water
    for zone in geometry["zones"]:
        m = polygon_mask(zone["polygon"], X, Y)
        h = float(zone["height_m"])
        if np.isinf(h):
            stripes = ((np.arange(width_px)[None, :] + np.arange(height_px)[:, None]) // 4) % 2 == 0
            img[m] = _NO_FLY
            img[m & stripes] = (_NO_FLY * 0.6).astype(np.uint8)
            mask |= m
        else:
            f = min(1.0, h / z_max_m)
            # Roofs stay coverable: not in the mask, so coverage colours show over them once seen.
            img[m] = (_BUILDING_LOW * (1 - f) + _BUILDING_HIGH * f).astype(np.uint8)
    return img, mask


def quality_colors(q: np.ndarray) -> np.ndarray:
    """Maps quality values in [0, 1] to RGB uint8 through the ramp."""
    x = np.clip(q, 0.0, 1.0) * (len(_RAMP) - 1)
    i = np.minimum(x.astype(np.int64), len(_RAMP) - 2)
    f = (x - i)[..., None]
    return (_RAMP[i] * (1 - f) + _RAMP[i + 1] * f).astype(np.uint8)


def frame_size(w_m: float, h_m: float, long_px: int) -> tuple[int, int]:
    """(width, height) in pixels of a frame whose longer side is ``long_px``: wide and tall
    areas alike stay within the engine's image limit (a tall area used to ask for more)."""
    if w_m >= h_m:
        return long_px, max(1, int(round(long_px * h_m / w_m)))
    return max(1, int(round(long_px * w_m / h_m))), long_px


class Renderer:
    """Draws one frame of a :class:`swarmcover._engine.World` into an (H, W, 3) uint8 array."""

    def __init__(self, width_px: int = 512):
        #: Size of the frame's longer side, pixels (the shorter one follows the area's aspect).
        self.width_px = int(width_px)
        self.trails: list[collections.deque[tuple[float, float]]] = []
        self._map_cache: tuple | None = None

    def reset(self) -> None:
        self.trails = []
        self._map_cache = None

    def _draw_map(self, world, img: np.ndarray, w_m: float, h_m: float, raw: np.ndarray) -> None:
        """Paints outline, holes and zones (cached per episode: the map changes only at reset)."""
        geometry = world.map_geometry()
        if geometry["plain"]:
            return
        H, W, _ = img.shape
        key = (W, H, repr(geometry))
        if self._map_cache is None or self._map_cache[0] != key:
            layer, mask = map_layer(geometry, W, H, w_m, h_m)
            buildings = (layer.sum(axis=2) > 0) & ~mask
            self._map_cache = (key, layer, mask, buildings)
        _, layer, mask, buildings = self._map_cache
        img[mask] = layer[mask]
        uncovered = buildings & (raw == 0)
        img[uncovered] = layer[uncovered]

    def record(self, states: np.ndarray) -> None:
        if len(self.trails) != len(states):
            # The last `MAX_TRAIL` positions of each drone (a deque drops the oldest in O(1)).
            self.trails = [collections.deque(maxlen=MAX_TRAIL) for _ in range(len(states))]
        for t, s in zip(self.trails, states):
            t.append((float(s[0]), float(s[1])))

    def frame(self, world) -> np.ndarray:
        w_m, h_m = world.area_size_m
        W, H = frame_size(w_m, h_m, self.width_px)
        raw = world.quality_image(W, H)
        img = quality_colors(raw.astype(np.float32) / 255.0)
        img[raw == 0] = _UNCOVERED
        self._draw_map(world, img, w_m, h_m, raw)
        sx, sy = W / w_m, H / h_m

        def to_px(x, y):
            return (np.asarray(x) * sx, (h_m - np.asarray(y)) * sy)

        def put(px, py, color):
            px = np.asarray(px).round().astype(np.int64)
            py = np.asarray(py).round().astype(np.int64)
            ok = (px >= 0) & (px < W) & (py >= 0) & (py < H)
            img[py[ok], px[ok]] = color

        for trail in self.trails:
            if len(trail) >= 2:
                pts = np.asarray(trail)
                seg = np.linspace(0.0, 1.0, 4)[None, :, None]
                a, b = pts[:-1, None, :], pts[1:, None, :]
                line = (a + (b - a) * seg).reshape(-1, 2)
                put(*to_px(line[:, 0], line[:, 1]), _TRAIL)
        for x0, y0, x1, y1 in world.footprints:
            n = max(8, int(2 * max(x1 - x0, y1 - y0) * max(sx, sy)))
            t = np.linspace(0.0, 1.0, n)
            xs = np.concatenate([x0 + (x1 - x0) * t, np.full(n, x1), x1 - (x1 - x0) * t, np.full(n, x0)])
            ys = np.concatenate([np.full(n, y0), y0 + (y1 - y0) * t, np.full(n, y1), y1 - (y1 - y0) * t])
            put(*to_px(xs, ys), _FOOTPRINT)
        r = max(2.0, 0.006 * W)
        dy, dx = np.mgrid[-int(r): int(r) + 1, -int(r): int(r) + 1]
        disk = dx**2 + dy**2 <= r * r
        for k, s in enumerate(world.states):
            cx, cy = to_px(s[0], s[1])
            put(cx + dx[disk], cy + dy[disk], _LEADER if k == 0 else _FOLLOWER)
        return img
