"""Pixel-level helpers shared by the stages (foundation: numpy and cv2 only).

Convention: images are (H, W) or (H, W, C) arrays; a halving maps pixel (x, y) of the
halved image to the 2x2 block whose centre is (2x + 0.5, 2y + 0.5) of its source.
"""

from __future__ import annotations

import cv2
import numpy as np


def halved(image: np.ndarray) -> np.ndarray:
    """The image at half size, each pixel the mean of a 2x2 block (an odd last row or
    column is dropped). OpenCV's 2x2 area path is several times faster than other factors."""
    h, w = image.shape[:2]
    return np.asarray(cv2.resize(image, (w // 2, h // 2), interpolation=cv2.INTER_AREA))


class Pyramid:
    """A photo and its halvings, each made on first use and kept.

    The marker search and the segmentation both work on halved copies of the photo; handed
    the same pyramid they share them (a 12 MP photo's first halving is its costliest step
    after decoding, and every fresh image-sized array costs its page faults).
    """

    __slots__ = ("_levels",)

    def __init__(self, image: np.ndarray) -> None:
        self._levels = [image]

    @property
    def base(self) -> np.ndarray:
        """The full-resolution image."""
        return self._levels[0]

    def level(self, halvings: int) -> np.ndarray:
        """The image halved ``halvings`` times (0: the image itself)."""
        if halvings < 0:
            raise ValueError(f"halvings must be >= 0, got {halvings}")
        while len(self._levels) <= halvings:
            self._levels.append(halved(self._levels[-1]))
        return self._levels[halvings]


def as_pyramid(image: np.ndarray | Pyramid) -> Pyramid:
    """``image`` itself when it is a pyramid, else a new one over it."""
    return image if isinstance(image, Pyramid) else Pyramid(image)
