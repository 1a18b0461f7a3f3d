"""2D orientation maps of hair images: a difference-of-Gaussians pre-filter, then a bank of oriented Gabor
filters; per pixel the angle of the strongest response and a confidence from how peaked the responses are.

The hair-capture standard (Paris et al. 2004, "Capture of hair geometry from multiple images"; used by Nam et
al. 2019, "Strand-accurate multi-view hair capture", which the paper follows for state estimation):

- pre-filter: DoG, G(sigma_low) * I - G(sigma_high) * I (defaults 0.4 / 10 px): removes shading and keeps the
  strand-scale detail;
- filter bank over `num_angles` angles in [0, pi) (default 180): an even Gabor kernel
  K_theta(u, v) = exp(-(v^2 / (2 sigma_x^2) + u^2 / (2 sigma_y^2))) cos(2 pi f v), zero mean, with u along the
  line direction theta and v across it (defaults sigma_x 1.8 px, sigma_y 2.4 px, f 0.23 cycles/px). A bright or
  dark line at angle theta gives the largest |K_theta * I|;
- orientation: the argmax angle, refined by a parabola through the three responses around it (sub-degree with
  1 degree bins); then a confidence-weighted Gaussian smoothing of the doubled-angle field (`smooth_sigma`),
  which on rendered hair halves the median error and cuts the 90th percentile by three;
- confidence (Paris et al.'s response variance): sqrt(sum_theta w(theta) (F(theta*) - F(theta))^2 / num_angles)
  with F the response magnitudes and w = sin^2(theta - theta*) in place of the squared angular distance (equal
  near theta*; see `_confidence`): high where one angle dominates, 0 on flat or isotropic texture. Its scale
  follows the image contrast (the DoG of an image in [0, 1]).

Angles are image angles: x right, y down, measured from +x toward +y, in [0, pi) (a line, v ~ -v).
Filtering is OpenCV (`cv2.filter2D`, reflect-101 borders), streamed over the angles;
`estimate_orientation_torch` is the same computation on a torch device (conv2d, all angles of a view at once).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from hairbot.errors import ConfigError

_SUPERSAMPLE = 4
"""Sub-samples per pixel and axis when sampling the Gabor kernels."""


@dataclass(kw_only=True)
class OrientationConfig:
    """The DoG + Gabor filter bank (pixel units)."""

    num_angles: int = 180
    """Filter angles, evenly spaced over [0, pi)."""
    sigma_x: float = 1.8
    """Gabor envelope std across the line (the modulation direction), px."""
    sigma_y: float = 2.4
    """Gabor envelope std along the line, px."""
    frequency: float = 0.23
    """Gabor modulation frequency across the line, cycles per px."""
    dog_sigmas: tuple[float, float] = (0.4, 10.0)
    """Difference-of-Gaussians pre-filter (fine, coarse) stds, px; (0, 0) turns it off."""
    half_size: int = 0
    """Kernel half width, px (0: ceil(3 max(sigma_x, sigma_y)))."""
    smooth_sigma: float = 2.0
    """Std of the confidence-weighted Gaussian smoothing of the doubled-angle field, px (0: none)."""

    def validate(self) -> "OrientationConfig":
        if not (isinstance(self.num_angles, int) and 4 <= self.num_angles <= 720):
            raise ConfigError(f"OrientationConfig.num_angles: expected an int in [4, 720], got {self.num_angles!r}")
        for name in ("sigma_x", "sigma_y", "frequency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"OrientationConfig.{name}: expected a finite number > 0, got {value!r}")
        lo, hi = self.dog_sigmas
        if not ((lo == hi == 0) or (0 < lo < hi)):
            raise ConfigError(f"OrientationConfig.dog_sigmas: expected 0 < fine < coarse or (0, 0), got {(lo, hi)}")
        if not (math.isfinite(self.smooth_sigma) and 0 <= self.smooth_sigma <= 20):
            raise ConfigError(f"OrientationConfig.smooth_sigma: expected in [0, 20] px, got {self.smooth_sigma!r}")
        if not (isinstance(self.half_size, int) and 0 <= self.half_size <= 64):
            raise ConfigError(f"OrientationConfig.half_size: expected an int in [0, 64], got {self.half_size!r}")
        return self

    @property
    def radius(self) -> int:
        """Kernel half width in px."""
        return self.half_size or math.ceil(3 * max(self.sigma_x, self.sigma_y))

    def angles(self) -> np.ndarray:
        """The filter angles [N] rad, k pi / N."""
        return np.arange(self.num_angles) * (math.pi / self.num_angles)


@dataclass
class OrientationMap:
    """A view's 2D orientation field."""

    angle: np.ndarray
    """[H, W] float32 rad in [0, pi): line direction in the image (x right, y down, from +x toward +y)."""
    confidence: np.ndarray
    """[H, W] float32 >= 0: response variance (Paris et al.); 0 outside the mask."""

    def direction(self) -> np.ndarray:
        """Unit image-plane line directions (cos, sin) [H, W, 2]."""
        return np.stack([np.cos(self.angle), np.sin(self.angle)], axis=-1)


def gabor_bank(config: OrientationConfig) -> np.ndarray:
    """Zero-mean, unit-L1 even Gabor kernels, one per angle: [N, 2r+1, 2r+1] float32 (kernel k's line runs at
    angle k pi / N in image coordinates)."""
    r, sub = config.radius, _SUPERSAMPLE
    size = 2 * r + 1
    # Sample points: sub x sub per pixel, averaged (box-filtered kernels alias less at oblique angles).
    grid = (np.arange(size * sub) + 0.5) / sub - 0.5 - r
    y, x = np.meshgrid(grid, grid, indexing="ij")
    kernels = []
    for theta in config.angles():
        u = x * math.cos(theta) + y * math.sin(theta)  # along the line
        v = -x * math.sin(theta) + y * math.cos(theta)  # across it
        envelope = np.exp(-(v**2) / (2 * config.sigma_x**2) - u**2 / (2 * config.sigma_y**2))
        k = envelope * np.cos(2 * math.pi * config.frequency * v)
        k = k.reshape(size, sub, size, sub).mean((1, 3))
        envelope = envelope.reshape(size, sub, size, sub).mean((1, 3))
        k -= envelope * (k.sum() / envelope.sum())  # zero mean: flat regions give no response
        kernels.append(k / np.abs(k).sum())
    return np.stack(kernels).astype(np.float32)


def to_gray(image: np.ndarray) -> np.ndarray:
    """uint8 or float RGB [H, W, 3] or gray [H, W] -> float32 gray [H, W] in [0, 1] (uint8 / 255)."""
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[-1] == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.dtype == np.uint8 else image @ [0.299, 0.587, 0.114]
    if image.ndim != 2:
        raise ConfigError(f"orientation: expected an image [H, W] or [H, W, 3], received shape {image.shape}")
    if image.dtype == np.uint8:
        return image.astype(np.float32) / 255.0
    return image.astype(np.float32)


def dog_filter(gray: np.ndarray, config: OrientationConfig) -> np.ndarray:
    """The DoG pre-filter of a float gray image [H, W] (identity when dog_sigmas is (0, 0))."""
    lo, hi = config.dog_sigmas
    if hi == 0:
        return gray
    fine = cv2.GaussianBlur(gray, (0, 0), lo, borderType=cv2.BORDER_REFLECT_101)
    coarse = cv2.GaussianBlur(gray, (0, 0), hi, borderType=cv2.BORDER_REFLECT_101)
    return fine - coarse


class OrientationEstimator:
    """The filter bank, built once; `estimate(image, mask)` -> `OrientationMap` (OpenCV, CPU).

    Streams over the angles: per angle one `cv2.filter2D`, then the running argmax (with the responses on
    either side of it, for the parabola) and six moments of the responses, from which the confidence follows
    in closed form (`_confidence`); memory is a few [H, W] images whatever `num_angles` is."""

    def __init__(self, config: OrientationConfig | None = None):
        self.config = (config or OrientationConfig()).validate()
        self.kernels = gabor_bank(self.config)  # [N, k, k]

    def estimate(self, image: np.ndarray, mask: np.ndarray | None = None) -> OrientationMap:
        """image: RGB [H, W, 3] or gray [H, W] (uint8 or float in [0, 1]); mask [H, W] bool (None: everywhere)."""
        filtered = dog_filter(to_gray(image), self.config)
        h, w = filtered.shape
        if mask is not None:
            mask = np.asarray(mask, bool)
            if mask.shape != (h, w):
                raise ConfigError(f"orientation: mask shape {mask.shape} does not match the image {(h, w)}")
        n = self.config.num_angles
        two_theta = 2.0 * self.config.angles()
        moments = [np.zeros((h, w), np.float32) for _ in range(6)]  # sum F, F^2, F cos, F sin, F^2 cos, F^2 sin
        s1, s2, c1, n1, c2, n2 = moments
        best = np.full((h, w), -1.0, np.float32)
        best_prev, best_next, square = (np.zeros((h, w), np.float32) for _ in range(3))
        index = np.zeros((h, w), np.int64)
        moved = np.zeros((h, w), bool)  # the argmax moved to the previous angle: its next neighbour is this one
        first = prev = None
        for k in range(n):
            f = np.abs(cv2.filter2D(filtered, cv2.CV_32F, self.kernels[k], borderType=cv2.BORDER_REFLECT_101))
            np.copyto(best_next, f, where=moved)
            up = f > best
            np.copyto(best, f, where=up)
            index[up] = k
            if prev is not None:
                np.copyto(best_prev, prev, where=up)
            moved = up
            cv2.multiply(f, f, square)
            cv2.accumulate(f, s1)
            cv2.accumulate(square, s2)
            c, s = float(np.cos(two_theta[k])), float(np.sin(two_theta[k]))
            cv2.scaleAdd(f, c, c1, c1)
            cv2.scaleAdd(f, s, n1, n1)
            cv2.scaleAdd(square, c, c2, c2)
            cv2.scaleAdd(square, s, n2, n2)
            first = f if k == 0 else first
            prev = f
        # Wrap-around neighbours: the bin before 0 is N-1, the bin after N-1 is 0.
        np.copyto(best_prev, prev, where=index == 0)
        np.copyto(best_next, first, where=moved)
        angle = _refine(index, best, best_prev, best_next, n).astype(np.float32)
        conf = _confidence(best, two_theta[index], moments, n).astype(np.float32)
        if mask is not None:
            conf[~mask] = 0.0
        if self.config.smooth_sigma > 0:
            angle, conf = _smooth(angle, conf, self.config.smooth_sigma)
            if mask is not None:
                conf[~mask] = 0.0
        return OrientationMap(angle=angle, confidence=conf)


def _smooth(angle: np.ndarray, conf: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Confidence-weighted Gaussian mean of the doubled-angle vectors conf (cos 2a, sin 2a): the new angle is
    half its angle, the new confidence its length (confident, coherent neighbourhoods stay high)."""
    c = cv2.GaussianBlur(conf * np.cos(2 * angle), (0, 0), sigma, borderType=cv2.BORDER_REFLECT_101)
    s = cv2.GaussianBlur(conf * np.sin(2 * angle), (0, 0), sigma, borderType=cv2.BORDER_REFLECT_101)
    return (0.5 * np.arctan2(s, c) % math.pi).astype(np.float32), np.hypot(c, s).astype(np.float32)


def _refine(index, f0, fm, fp, n: int):
    """Argmax bin + the vertex of the parabola through (k-1, k, k+1), wrapped into [0, pi). numpy or torch."""
    denom = fm - 2 * f0 + fp
    ok = denom < -1e-12
    if isinstance(f0, torch.Tensor):
        shift = torch.where(ok, 0.5 * (fm - fp) / torch.where(ok, denom, -torch.ones_like(denom)), 0.0)
        return ((index + shift.clamp(-0.5, 0.5)) * (math.pi / n)) % math.pi
    shift = np.where(ok, 0.5 * (fm - fp) / np.where(ok, denom, -1.0), 0.0)
    return ((index + np.clip(shift, -0.5, 0.5)) * (math.pi / n)) % math.pi


def _confidence(f0, two_theta_best, moments, n: int):
    """sqrt(sum_k w_k (f0 - F_k)^2 / N) with w_k = sin^2(theta_k - theta*), from the moments (sum F, sum F^2,
    sum F cos 2theta, sum F sin 2theta, sum F^2 cos 2theta, sum F^2 sin 2theta): w_k = (1 - cos 2theta_k
    cos 2theta* - sin 2theta_k sin 2theta*) / 2, and over evenly spaced angles sum cos = sum sin = 0.
    sin^2 stands in for Paris et al.'s squared angular distance (equal near theta*, periodic, bounded): it is
    what lets the sum be accumulated while filtering. numpy or torch."""
    s1, s2, c1, n1, c2, n2 = moments
    if isinstance(f0, torch.Tensor):
        c, s = two_theta_best.cos(), two_theta_best.sin()
    else:
        c, s = np.cos(two_theta_best), np.sin(two_theta_best)
    var = 0.5 * n * f0 * f0 - f0 * (s1 - c * c1 - s * n1) + 0.5 * (s2 - c * c2 - s * n2)
    if isinstance(var, torch.Tensor):
        return (var.clamp_min(0.0) / n).sqrt()
    return np.sqrt(np.maximum(var, 0.0) / n)


def estimate_orientation(
    image: np.ndarray, mask: np.ndarray | None = None, config: OrientationConfig | None = None
) -> OrientationMap:
    """`OrientationEstimator(config).estimate(image, mask)` (builds the bank on every call)."""
    return OrientationEstimator(config).estimate(image, mask)


def estimate_orientation_torch(
    images: torch.Tensor | np.ndarray,
    masks: torch.Tensor | np.ndarray | None = None,
    config: OrientationConfig | None = None,
    device: str | torch.device = "cpu",
) -> tuple[torch.Tensor, torch.Tensor]:
    """The same estimate for a batch of views on a torch device: images [B, H, W] float gray in [0, 1] (or
    uint8), masks [B, H, W] bool -> (angle [B, H, W] rad, confidence [B, H, W]). One view at a time goes
    through conv2d with all angles (the N responses of a 1280 x 720 view are 0.66 GB in float32); borders are
    reflect-101 like the OpenCV path's."""
    config = (config or OrientationConfig()).validate()
    x = torch.as_tensor(images, device=device)
    x = x.float() / 255.0 if x.dtype == torch.uint8 else x.float()
    if x.dim() != 3:
        raise ConfigError(f"estimate_orientation_torch: expected images [B, H, W], received {tuple(x.shape)}")
    n, r = config.num_angles, config.radius
    weight = torch.as_tensor(gabor_bank(config), device=device)[:, None]  # [N, 1, k, k]
    two_theta = torch.as_tensor(2.0 * config.angles(), device=device, dtype=torch.float32)  # [N]
    cos2, sin2 = two_theta.cos(), two_theta.sin()
    angles, confs = [], []
    for view in x:
        f = _dog_torch(view[None, None], config)
        resp = torch.nn.functional.conv2d(torch.nn.functional.pad(f, (r, r, r, r), mode="reflect"), weight)
        flat = resp[0].abs().reshape(n, -1)  # [N, P]
        best = flat.argmax(0)
        f0 = flat.gather(0, best[None])[0]
        fm = flat.gather(0, ((best - 1) % n)[None])[0]
        fp = flat.gather(0, ((best + 1) % n)[None])[0]
        sq = flat * flat
        moments = (flat.sum(0), sq.sum(0), cos2 @ flat, sin2 @ flat, cos2 @ sq, sin2 @ sq)
        angles.append(_refine(best, f0, fm, fp, n).reshape(view.shape))
        confs.append(_confidence(f0, two_theta[best], moments, n).reshape(view.shape))
    angle, conf = torch.stack(angles), torch.stack(confs)
    keep = None if masks is None else torch.as_tensor(masks, device=device).to(conf.dtype)
    if keep is not None:
        conf = conf * keep
    if config.smooth_sigma > 0:
        c = _gauss_torch((conf * (2 * angle).cos())[:, None], config.smooth_sigma)[:, 0]
        s = _gauss_torch((conf * (2 * angle).sin())[:, None], config.smooth_sigma)[:, 0]
        angle, conf = (0.5 * torch.atan2(s, c)) % math.pi, torch.hypot(c, s)
        if keep is not None:
            conf = conf * keep
    return angle, conf


def _dog_torch(x: torch.Tensor, config: OrientationConfig) -> torch.Tensor:
    lo, hi = config.dog_sigmas
    if hi == 0:
        return x
    return _gauss_torch(x, lo) - _gauss_torch(x, hi)


def _gauss_torch(x: torch.Tensor, sigma: float) -> torch.Tensor:
    """Separable Gaussian blur [B, 1, H, W] with OpenCV's kernel size for float images and reflected borders."""
    k = cv2.getGaussianKernel(int(round(sigma * 4 * 2 + 1)) | 1, sigma, cv2.CV_32F)[:, 0]
    kernel = torch.as_tensor(k, device=x.device)
    r = len(k) // 2
    h, w = x.shape[-2:]
    # Reflect padding requires pad < size; large blurs of small images fall back to replicate (edge) padding.
    mode = "reflect" if r < min(h, w) else "replicate"
    x = torch.nn.functional.conv2d(torch.nn.functional.pad(x, (r, r, 0, 0), mode=mode), kernel.view(1, 1, 1, -1))
    return torch.nn.functional.conv2d(torch.nn.functional.pad(x, (0, 0, r, r), mode=mode), kernel.view(1, 1, -1, 1))


def orientation_to_rgb(orientation: OrientationMap, mask: np.ndarray | None = None) -> np.ndarray:
    """Colour picture of a map: hue = 2 angle (a line's colour, the same for v and -v), value = confidence
    (normalised by its 99th percentile). -> uint8 RGB [H, W, 3]; black outside the mask."""
    conf = orientation.confidence
    scale = np.percentile(conf[conf > 0], 99) if (conf > 0).any() else 1.0
    value = np.clip(conf / max(scale, 1e-12), 0, 1)
    hsv = np.stack([orientation.angle * (180.0 / math.pi), np.ones_like(value), value], axis=-1).astype(
        np.float32
    )  # OpenCV float HSV: H in [0, 360)
    hsv[..., 0] = (2 * hsv[..., 0]) % 360.0
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    out = np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
    if mask is not None:
        out[~np.asarray(mask, bool)] = 0
    return out


def confidence_to_gray(orientation: OrientationMap) -> np.ndarray:
    """uint8 RGB [H, W, 3] grey picture of the confidence, normalised by its 99th percentile."""
    conf = orientation.confidence
    scale = np.percentile(conf[conf > 0], 99) if (conf > 0).any() else 1.0
    grey = np.clip(conf / max(scale, 1e-12) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=-1)
