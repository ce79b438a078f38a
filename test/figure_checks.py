"""What a person sees in a saved figure: artists at their data, and their colour in the image.

``saved_figures(monkeypatch)`` records every matplotlib figure saved while it
is active (with the file and dpi), so a test can look at the axes after a
plotting function has written its PNG and closed the figure. Data coordinates
map to image pixels through the axes' transform (scaled from the figure's dpi
to the saved dpi).
"""
from __future__ import annotations

import numpy as np


def saved_figures(monkeypatch) -> list:
    """From now on (for the test), every ``Figure.savefig`` is recorded: a list of (figure, path, dpi)."""
    import matplotlib.figure

    saved = []
    original = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        saved.append((self, fname, kwargs.get("dpi") or self.dpi))
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return saved


def rgb(colour) -> np.ndarray:
    """A matplotlib colour as 0-255 RGB."""
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(colour)) * 255.0


def to_pixels(ax, xy, saved_dpi: float, image_height: int) -> np.ndarray:
    """(N, 2) data coordinates -> (N, 2) (row, col) pixel positions in the saved image."""
    display = ax.transData.transform(np.asarray(xy, dtype=float).reshape(-1, 2))
    scale = saved_dpi / ax.figure.dpi
    return np.column_stack([image_height - display[:, 1] * scale, display[:, 0] * scale])


def colour_near(image: np.ndarray, pixel, colour, radius: int = 1, tolerance: float = 40.0) -> bool:
    """Whether some pixel within ``radius`` of (row, col) has ``colour`` (RGB distance ≤ tolerance)."""
    row, col = int(round(pixel[0])), int(round(pixel[1]))
    window = image[max(row - radius, 0):row + radius + 1, max(col - radius, 0):col + radius + 1, :3]
    return bool(window.size) and float(np.min(np.linalg.norm(window.astype(float) - rgb(colour), axis=-1))) <= tolerance


def lines_of_colour(ax, colour) -> list:
    """The Line2D artists of ``ax`` drawn in ``colour`` (alpha aside)."""
    from matplotlib.colors import to_rgb

    target = np.array(to_rgb(colour))
    return [line for line in ax.get_lines() if np.allclose(to_rgb(line.get_color()), target, atol=1e-6)]


def line_data(line) -> np.ndarray:
    return np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])


def closed_outlines(lines, min_vertices: int = 10) -> list:
    """Data of the lines that are closed polygons (first vertex = last), i.e. ellipse outlines."""
    out = []
    for line in lines:
        data = line_data(line)
        if len(data) >= min_vertices and np.allclose(data[0], data[-1], rtol=0, atol=1e-12):
            out.append(data)
    return out


def ellipse_match(outline: np.ndarray, centres: np.ndarray, covariances: np.ndarray,
                  sigmas=(1.0, 2.0, 3.0), rtol: float = 1e-6):
    """(index, sigma) of the (centre, covariance) whose k-σ ellipse
    (v - c)ᵀ Σ⁻¹ (v - c) = k² every vertex of ``outline`` lies on, or None."""
    vertices = outline[:-1]
    for index, (centre, covariance) in enumerate(zip(centres, covariances)):
        offset = vertices - np.asarray(centre, float)[:2]
        try:
            inverse = np.linalg.inv(np.asarray(covariance, float)[:2, :2])
        except np.linalg.LinAlgError:
            continue
        form = np.einsum("ni,ij,nj->n", offset, inverse, offset)
        for sigma in sigmas:
            if np.all(np.abs(form / sigma ** 2 - 1.0) <= rtol):
                return index, sigma
    return None
