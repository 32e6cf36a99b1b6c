"""Clean-up of a foreground mask into a silhouette (opening, closing, small blobs, small holes),
and the removal of a codec's chroma bleed from a foreground mask (what JPEG smears past a
person's outline at the background's brightness)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from voxpose_common.params import param


@dataclass
class CleanupParams:
    """Clean-up of a silhouette (segmentation_node parameters of the same names, applied live)."""

    # On the studio an opening lowered F1 (0.99 -> 0.96 with 3 / 5 px open / close). A 3 px closing
    # with the filling of enclosed holes up to 50 px mends the speckled outline where clothes are
    # the background's colour at shadow depth (called shadow by design: cam0 of `slow`): through
    # the graph slow 45 -> 32 mm, walk head located 98 %; measured in docs/segmentation.md.
    open_size: int = param(0, "morphological opening kernel, px (0: none)", minimum=0, live=True)
    close_size: int = param(3, "morphological closing kernel, px (0: none)", minimum=0, live=True)
    min_blob_area: int = param(40, "blobs smaller than this are removed, px", minimum=0, live=True)
    max_hole_area: int = param(50, "enclosed background regions up to this area are filled, px (0: none)",
                               minimum=0, live=True)


def padded_box(mask: np.ndarray, pad: int) -> tuple[slice, slice] | None:
    """The (rows, columns) slices of mask's bounding box grown by pad px on every side, clipped
    to the image; None when mask is empty."""
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    if w == 0:
        return None
    return (slice(max(y - pad, 0), min(y + h + pad, mask.shape[0])),
            slice(max(x - pad, 0), min(x + w + pad, mask.shape[1])))


def disc(size: int) -> np.ndarray:
    """An elliptic structuring element of size x size px."""
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def without_chroma_bleed(fg: np.ndarray, alpha: np.ndarray, band_lo: np.ndarray, band_hi: np.ndarray,
                         dark: np.ndarray, radius: int) -> np.ndarray:
    """The foreground without a codec's chroma bleed: after a 3 px closing (which gives back
    outline pixels the codec darkened into shadow), the pixels at the background's brightness
    (band_lo < alpha < band_hi; not the `dark` ones, judged on intensity) that lie within `radius`
    px both of a foreground pixel whose brightness changed and of the background: the rim between
    the two. Brightness survives the codec at full resolution, so the outline is where brightness
    changed; a region at the background's brightness but of another chromaticity keeps its inside
    (and, away from brightness changes, its rim). alpha: the brightness distortion per pixel;
    band_lo, band_hi, dark: per-pixel images of fg's size."""
    box = padded_box(fg, radius + 2)  # the closing and the dilation reach at most radius + 1 px
    if box is None:
        return fg
    m = cv2.morphologyEx(fg[box].astype(np.uint8), cv2.MORPH_CLOSE, disc(3)) > 0
    a = alpha[box]
    quiet = (a > band_lo[box]) & (a < band_hi[box]) & ~dark[box]
    near_change = cv2.dilate((m & ~quiet).astype(np.uint8), disc(2 * radius + 1)) > 0
    near_outside = cv2.dilate((~m).astype(np.uint8), disc(2 * radius + 1)) > 0
    out = np.zeros_like(fg)
    out[box] = m & ~(quiet & near_change & near_outside)
    return out


def fill_small_holes(m: np.ndarray, max_area: int) -> np.ndarray:
    """Fill the background regions (4-connected) that touch no image border and are at most
    max_area pixels: a person's silhouette has no small holes, a pixel whose colour happens to
    match the background does. Unlike a closing, the outline never moves."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(np.where(m > 0, 0, 255).astype(np.uint8), connectivity=4)
    if n <= 1:
        return m
    x, y, w, h, area = (stats[:, k] for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH,
                                               cv2.CC_STAT_HEIGHT, cv2.CC_STAT_AREA))
    inner = (x > 0) & (y > 0) & (x + w < m.shape[1]) & (y + h < m.shape[0])
    fill = inner & (area <= max_area)
    fill[0] = False  # label 0: the silhouette itself
    if not fill.any():
        return m
    out = m.copy()
    out[fill[labels]] = 255
    return out


def clean_silhouette(fg: np.ndarray, p: CleanupParams) -> np.ndarray:
    """Morphological opening and closing, removal of small blobs, then filling of small enclosed
    holes; uint8 0/255. Done inside the bounding box of the foreground with a margin of background
    wide enough that the result is that of the whole frame (`clean_whole_frame`), which the person
    covers a tenth of."""
    box = padded_box(fg, 2 * (max(p.open_size, p.close_size) // 2) + 2)  # closing grows a mask by the kernel radius
    if box is None:
        return np.zeros(fg.shape, np.uint8)
    rows, cols = box
    if (rows.stop - rows.start) * (cols.stop - cols.start) > 0.6 * fg.size:
        return clean_whole_frame(fg, p)
    # a crop that stops short of the image border has background all round: a region touching its
    # border is connected to the outside, as in the whole frame
    out = np.zeros(fg.shape, np.uint8)
    out[box] = clean_whole_frame(fg[box], p)
    return out


def clean_whole_frame(fg: np.ndarray, p: CleanupParams) -> np.ndarray:
    """clean_silhouette on the whole frame."""
    m: np.ndarray = np.where(fg, 255, 0).astype(np.uint8)
    if p.open_size > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (p.open_size,) * 2))
    if p.close_size > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (p.close_size,) * 2))
    if p.min_blob_area > 0:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        keep = (stats[:, cv2.CC_STAT_AREA] >= p.min_blob_area).astype(np.uint8) * 255
        keep[0] = 0
        if n > 1 and not keep[1:].all():
            m = keep[labels]
    if p.max_hole_area > 0:
        m = fill_small_holes(m, p.max_hole_area)
    return m
