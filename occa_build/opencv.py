"""OpenCV under the pinned arithmetic (see ``numerics``): ``from occa_build.opencv import cv2``."""

from occa_build.numerics import opencv

cv2 = opencv()
