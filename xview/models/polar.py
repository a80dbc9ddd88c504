"""Rotation-aware building blocks: polar views, circular CNN trunks, heading by circular correlation.

Both images of a pair are resampled in polar coordinates about their centres
(DESIGN §2 "Polar view": rows = angle, columns = radius, as ``cv2.warpPolar``).
The satellite crop is centred where the UAV's optical axis meets the ground,
and so is the UAV image, so a rotation about that point is a circular shift of
the polar rows. Trunks that convolve circularly along the angle keep that
exactly: rotating the satellite image by ``m`` angle bins shifts its feature
map by ``m`` rows. The heading is then the shift that best aligns the two
feature maps (a circular cross-correlation over the ``A`` shifts); it is
learned as a classification over the shifts, which converges within minutes
where concatenated global features (DESIGN §4) stay at chance.

Angles: the polar row ``i`` is the screen angle ``φ_i = 360°·i/A`` from image
+x toward image +y (clockwise on screen). The UAV's forward direction (image
up) lies at satellite azimuth ψ, so ``sat_polar(φ + ψ) ≈ uav_polar(φ)`` and the
correlation peaks at the shift ``s = ψ / (360°/A)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from xview import geometry as G
from xview.errors import ConfigError


class PolarSampler(nn.Module):
    """``cv2.warpPolar`` on tensors: (B, C, S, S) → (B, C, A, R), rows = angle, columns = radius.

    Row ``i`` samples the angle ``2π·i/A`` and column ``j`` the radius
    ``j/R·max_radius·S/2`` (``cv2.warpPolar`` with ``maxRadius = max_radius·S/2``),
    or with ``log_radius`` the radius ``min_radius·(max_radius/min_radius)^(j/R)·S/2``,
    so that a change of scale (altitude) is a shift along the columns.
    With ``supersample > 1`` each output bin averages a ``supersample²`` grid of
    bilinear samples around it, symmetric in angle, so that the outer rings do
    not alias and the k·90° identity stays exact.
    """

    def __init__(
        self, angles: int = 72, radii: int = 32, max_radius: float = 1.0, supersample: int = 2, log_radius: bool = False, min_radius: float = 1.0 / 64
    ):
        super().__init__()
        if angles < 4 or angles % 4:
            raise ConfigError(f"model.polar.angles={angles}: must be a multiple of 4 (so that k·90° rotations are whole shifts)")
        if radii < 2:
            raise ConfigError(f"model.polar.radii={radii}: must be >= 2")
        if not 0 < max_radius <= math.sqrt(2):
            raise ConfigError(f"model.polar.max_radius={max_radius}: a fraction of half the image side in (0, 1.41]")
        if supersample < 1:
            raise ConfigError(f"model.polar.supersample={supersample}: must be >= 1")
        self.angles, self.radii, self.supersample = angles, radii, supersample
        ss = supersample
        sub = (torch.arange(ss, dtype=torch.float64) - (ss - 1) / 2) / ss  # symmetric offsets within a bin
        phi = 2 * math.pi * (torch.arange(angles, dtype=torch.float64)[:, None] + sub[None, :]) / angles  # (A, ss)
        steps = (torch.arange(radii, dtype=torch.float64)[:, None] + sub[None, :] + (ss - 1) / (2 * ss)) / radii  # (R, ss) in [0, 1)
        if log_radius:  # cv2.WARP_POLAR_LOG: a scale change about the centre is a shift along the radius
            if not 0 < min_radius < max_radius:
                raise ConfigError(f"model.polar.min_radius={min_radius}: must lie in (0, max_radius={max_radius})")
            rho = min_radius * (max_radius / min_radius) ** steps
        else:
            rho = max_radius * steps
        phi = phi.reshape(-1)[:, None]  # (A·ss, 1)
        rho = rho.reshape(-1)[None, :]  # (1, R·ss)
        # grid_sample's normalised coordinates (align_corners=False): the image centre is 0, the edge ±1.
        grid = torch.stack([rho * torch.cos(phi), rho * torch.sin(phi)], -1)  # (A·ss, R·ss, 2): x, y
        self.register_buffer("grid", grid.float()[None], persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        b = images.shape[0]
        out = F.grid_sample(images, self.grid.to(images.dtype).expand(b, -1, -1, -1), mode="bilinear", padding_mode="zeros", align_corners=False)
        if self.supersample > 1:
            out = F.avg_pool2d(out, self.supersample)
        return out


class CircularConv(nn.Module):
    """Conv + BatchNorm + ReLU on polar maps (B, C, A, R): circular along the angle, zero-padded along the radius."""

    def __init__(self, c_in: int, c_out: int, kernel: int = 3, radial_stride: int = 1):
        super().__init__()
        self.pad = kernel // 2
        # the radius is zero-padded by the convolution itself (one copy fewer than padding it here: 12 % of a training step)
        self.conv = nn.Conv2d(c_in, c_out, kernel, stride=(1, radial_stride), padding=(0, self.pad), bias=False)
        self.bn = nn.BatchNorm2d(c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        p = self.pad
        return F.relu(self.bn(self.conv(F.pad(x, (0, 0, p, p), mode="circular"))), inplace=True)

    def forward_pair(self, first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
        """The layer on ``cat([first expanded to second's batch, second], 1)``, the convolution of ``first`` at its own batch:
        the convolution is linear in its input, so each half of it runs on its own channels and the two add before the
        BatchNorm (one UAV map against many crops: its half once, not once a crop; the same output to rounding)."""
        c, w = first.shape[1], self.conv.weight
        return F.relu(self.bn(self._conv(second, w[:, c:], None) + self._conv(first, w[:, :c], self.conv.bias)), inplace=True)

    def _conv(self, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
        """``self.conv`` with these weights (a slice of its input channels): circular along the angle, as :meth:`forward`."""
        p = self.pad
        return F.conv2d(F.pad(x, (0, 0, p, p), mode="circular"), weight, bias, self.conv.stride, self.conv.padding)


class PolarTrunk(nn.Module):
    """A small CNN on one image's polar view: (B, 3, S, S) → (B, D, A, R') feature map.

    Strides are along the radius only, so every layer, and the trunk, commutes
    with circular shifts along the angle (rotations about the image centre).
    ``widths`` are the channels of each layer; ``radial_strides`` where the
    radius is halved.
    """

    def __init__(self, sampler: PolarSampler, widths: Sequence[int] = (32, 64, 64, 96, 96), radial_strides: Sequence[int] = (1, 2), kernel: int = 3):
        super().__init__()
        self.sampler = sampler
        layers, c = [], 3
        for i, w in enumerate(widths):
            layers.append(CircularConv(c, int(w), kernel, 2 if i in set(radial_strides) else 1))
            c = int(w)
        self.layers = nn.Sequential(*layers)
        self.out_channels = c

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.layers(self.sampler(images))

    def forward_with(self, images: torch.Tensor, layer: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The output map and the map after layer ``layer`` (0-based; negative counts from the last)."""
        stop = self.check_layer(layer) + 1
        x = self.layers[:stop](self.sampler(images))
        return self.layers[stop:](x), x

    def check_layer(self, layer: int) -> int:
        """``layer`` as a 0-based index into the trunk's layers; a ConfigError if it names none."""
        n = len(self.layers)
        if not -n <= layer < n:
            raise ConfigError(f"model.fine_scale_layer={layer}: the trunk has {n} layers (model.widths); use 0..{n - 1} or a negative index")
        return layer % n

    def radial_size(self, layer: int | None = None) -> int:
        """The radial size of the map after layer ``layer`` (0-based; default: the output)."""
        r = self.sampler.radii
        for layer_ in self.layers if layer is None else self.layers[: self.check_layer(layer) + 1]:
            r = strided_radii(r, layer_.conv.stride[1])
        return r


def strided_radii(radii: int, stride: int) -> int:
    """The radial size after a 3-wide convolution of ``stride`` along the radius, zero-padded by one."""
    return (radii - 1) // stride + 1


def angular_descriptor(feature_map: torch.Tensor) -> torch.Tensor:
    """(B, D, A, R') → (B, D, A): mean over the radius, unit Frobenius norm per sample."""
    d = feature_map.float().mean(-1)
    return d / d.flatten(1).norm(dim=1).clamp_min(1e-6)[:, None, None]


def angular_spectrum(u: torch.Tensor) -> torch.Tensor:
    """(…, D, A) descriptors' spectra along the angle: what :func:`circular_correlation` correlates (an index keeps them)."""
    return torch.fft.rfft(u.float(), dim=-1)


def correlation_of_spectra(fu: torch.Tensor, fv: torch.Tensor, a: int) -> torch.Tensor:
    """:func:`circular_correlation` from the spectra (:func:`angular_spectrum`) of ``u`` and ``v`` and the angle count ``a``."""
    return torch.fft.irfft((fu.conj() * fv).sum(1), n=a, dim=-1)


def circular_correlation(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``c[s] = Σ_{d,φ} u[d, φ]·v[d, φ + s]`` over every circular shift ``s``: (B, D, A) × (B, D, A) → (B, A)."""
    return correlation_of_spectra(angular_spectrum(u), angular_spectrum(v), u.shape[-1])


def pairwise_circular_correlation(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Every UAV against every satellite descriptor: (N, D, A) × (M, D, A) → (N, M, A)."""
    a = u.shape[-1]
    fu = torch.fft.rfft(u.float(), dim=-1).conj()
    fv = torch.fft.rfft(v.float(), dim=-1)
    spec = torch.einsum("ndf,mdf->nmf", fu, fv)
    return torch.fft.irfft(spec, n=a, dim=-1)


def radial_correlation(u: torch.Tensor, v: torch.Tensor, shifts: int, offset: int = 0) -> torch.Tensor:
    """Normalised cross-correlation along the radius, per angle: (B, D, A, R) × (B, D, A, R) → (B, A, 2·shifts + 1).

    ``c[a, j] = Σ_{d,r} ū[d, a, r]·v̄[d, a, r + j − shifts + offset]`` with ``ū``, ``v̄``
    zero-mean along the radius and of unit norm per angle; beyond the last
    radius ``v̄`` is zero. In log-polar views a change of scale about the
    centre is a shift along the radius, so the peak's column tells, for each
    direction around the look point, the scale of the UAV image against the
    satellite's: altitude overall, tilt by how it differs ahead and behind.
    ``offset`` centres the window of shifts elsewhere than on equal scales
    (negative: the satellite's features at smaller radii, a UAV image that
    shows the ground larger than the crop does).
    """
    with torch.autocast(u.device.type, enabled=False):  # fp32 even in a bf16 run: the correlations differ in their third digit
        un, vn = (x.float() - x.float().mean(-1, keepdim=True) for x in (u, v))
        gram = torch.einsum("bdar,bdas->bars", un, vn)  # (B, A, R, R): Σ_d ū[r]·v̄[s]
        norm = (un.square().sum((1, 3)) * vn.square().sum((1, 3))).clamp_min(1e-24).sqrt()  # (B, A)
        g = gram / norm[..., None, None]
        return torch.stack([torch.diagonal(g, j - shifts + offset, -2, -1).sum(-1) for j in range(2 * shifts + 1)], -1)


def bin_width_deg(angles: int) -> float:
    return 360.0 / angles


def heading_targets(heading_deg: torch.Tensor, angles: int) -> torch.Tensor:
    """Soft targets (B, A) over the shifts: the two bins around ψ, weighted linearly (sums to 1)."""
    return two_bin_targets(torch.remainder(heading_deg.float(), 360.0) / bin_width_deg(angles), angles, circular=True)


def two_bin_targets(pos: torch.Tensor, bins: int, circular: bool) -> torch.Tensor:
    """Soft targets (B, bins) at fractional bin positions (B,): the two bins around each, weighted linearly (sums to 1).

    ``circular``: the last bin's neighbour is the first (angles); otherwise
    ``pos`` lies in [0, bins − 1] and the last bin takes a position on it whole.
    """
    low = torch.floor(pos)
    frac = pos - low
    low = low.long()
    high = (low + 1) % bins if circular else (low + 1).clamp(max=bins - 1)
    target = torch.zeros(len(pos), bins, device=pos.device)
    target.scatter_(1, (low % bins)[:, None], (1 - frac)[:, None])
    target.scatter_add_(1, high[:, None], frac[:, None])
    return target


def soft_cross_entropy(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The mean cross-entropy of (B, K) logits against (B, K) soft targets."""
    return -(target * F.log_softmax(logits.float(), -1)).sum(-1).mean()


def heading_from_logits(logits: torch.Tensor, window: int = 2) -> torch.Tensor:
    """ψ̂ (B,) degrees in [−180, 180): the arg-max shift, refined by the softmax-weighted mean of its ±window neighbours."""
    a = logits.shape[-1]
    best = logits.argmax(-1)
    offsets = torch.arange(-window, window + 1, device=logits.device)
    idx = (best[:, None] + offsets[None, :]) % a
    w = torch.softmax(logits.float().gather(1, idx), -1)
    pos = best.float() + (w * offsets[None, :].float()).sum(-1)
    return G.wrap_deg(pos * bin_width_deg(a))


def heading_bin(heading_deg: torch.Tensor, angles: int) -> torch.Tensor:
    """Nearest shift (B,) long of headings (B,) degrees."""
    return torch.round(torch.remainder(heading_deg.float(), 360.0) / bin_width_deg(angles)).long() % angles


def interval_bin_centres(lo: float, hi: float, bins: int, device=None) -> torch.Tensor:
    """The centres (bins,) of ``bins`` equal bins over [lo, hi]."""
    return lo + (torch.arange(bins, device=device, dtype=torch.float32) + 0.5) * ((hi - lo) / bins)


def interval_targets(value: torch.Tensor, lo: float, hi: float, bins: int) -> torch.Tensor:
    """Soft targets (B, bins) of values (B,) over equal bins of [lo, hi]: the two nearest centres, weighted linearly.

    Values beyond the first or last centre go wholly to that bin; the targets'
    mean over the centres is the value itself within them (the identity that
    the expectation of :func:`interval_expectation` is trained toward).
    """
    return two_bin_targets(((value.float() - lo) / ((hi - lo) / bins) - 0.5).clamp(0.0, bins - 1.0), bins, circular=False)


def interval_expectation(logits: torch.Tensor, lo: float, hi: float) -> torch.Tensor:
    """The softmax-weighted mean (B,) of the bin centres of (B, bins) logits over [lo, hi] (differentiable)."""
    return (torch.softmax(logits.float(), -1) * interval_bin_centres(lo, hi, logits.shape[-1], logits.device)).sum(-1)


def align(feature_map: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
    """Rows of (B, D, A, R) satellite maps rotated into the UAV frame: ``out[..., φ, :] = map[..., φ + shift, :]``."""
    b, d, a, r = feature_map.shape
    idx = (torch.arange(a, device=feature_map.device)[None, :] + shift[:, None]) % a  # (B, A)
    return feature_map.gather(2, idx[:, None, :, None].expand(b, d, a, r))


def to_uav_frame(rel_xy: torch.Tensor, heading_deg: torch.Tensor) -> torch.Tensor:
    """(B, 2) east/north metres → (forward, right) metres of a UAV heading ψ (compass)."""
    psi = heading_deg.float() * (math.pi / 180.0)
    s, c = torch.sin(psi), torch.cos(psi)
    x, y = rel_xy[:, 0], rel_xy[:, 1]
    return torch.stack([x * s + y * c, x * c - y * s], -1)


def from_uav_frame(rel_fr: torch.Tensor, heading_deg: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`to_uav_frame`: (forward, right) metres → (east, north) metres."""
    psi = heading_deg.float() * (math.pi / 180.0)
    s, c = torch.sin(psi), torch.cos(psi)
    f, r = rel_fr[:, 0], rel_fr[:, 1]
    return torch.stack([f * s + r * c, f * c - r * s], -1)


@dataclass(frozen=True)
class PolarTrunkSettings:
    """The keys of the polar views and trunks that every polar network has (``model=camera_polar_hybrid``,
    ``camera_polar_regression``, ``scene_polar``): ``angles`` bins of heading, ``radii`` of the polar views (log-spaced from
    ``min_radius`` with ``log_radius``, to ``max_radius`` of half the image side, ``supersample``² samples a bin), and the
    trunks' ``widths`` and ``radial_strides`` (:class:`PolarTrunk`)."""

    angles: int = 72
    radii: int = 32
    log_radius: bool = False
    min_radius: float = 1.0 / 64
    max_radius: float = 1.0
    supersample: int = 2
    widths: Sequence[int] = (32, 64, 64, 96, 96)
    radial_strides: Sequence[int] = (1, 2)

    def heading_head(self) -> "PolarHeadingHead":
        """The two polar trunks and their heading correlation, as these keys say."""
        return PolarHeadingHead(
            self.angles,
            self.radii,
            max_radius=self.max_radius,
            supersample=self.supersample,
            log_radius=self.log_radius,
            min_radius=self.min_radius,
            widths=self.widths,
            radial_strides=self.radial_strides,
        )


class PolarHeadingHead(nn.Module):
    """Heading by circular correlation of the two polar feature maps (the rotation-aware heading head).

    Two unshared :class:`PolarTrunk` (UAV, satellite); their radially pooled,
    normalised angular descriptors are correlated over all ``A`` shifts, and
    the correlation, times a learned temperature, is the heading's logits over
    the ``A`` bins (trained by cross-entropy on :func:`heading_targets`).
    """

    def __init__(
        self,
        angles: int = 72,
        radii: int = 32,
        *,
        max_radius: float = 1.0,
        supersample: int = 2,
        log_radius: bool = False,
        min_radius: float = 1.0 / 64,
        widths: Sequence[int] = (32, 64, 64, 96, 96),
        radial_strides: Sequence[int] = (1, 2),
    ):
        super().__init__()
        self.angles = angles
        self.uav_trunk = PolarTrunk(PolarSampler(angles, radii, max_radius, supersample, log_radius, min_radius), widths, radial_strides)
        self.sat_trunk = PolarTrunk(PolarSampler(angles, radii, max_radius, supersample, log_radius, min_radius), widths, radial_strides)
        self.log_temperature = nn.Parameter(torch.tensor(math.log(10.0)))

    def logits(self, uav_map: torch.Tensor, sat_map: torch.Tensor) -> torch.Tensor:
        """(B, A) heading logits; a (1, …) UAV map broadcasts over (k, …) satellite maps."""
        return self.log_temperature.exp() * circular_correlation(angular_descriptor(uav_map), angular_descriptor(sat_map))

    def loss(self, logits: torch.Tensor, heading_deg: torch.Tensor) -> torch.Tensor:
        """Cross-entropy of the logits against the two-bin soft target of the true heading."""
        return soft_cross_entropy(logits, heading_targets(heading_deg, self.angles))


class AlignedPoseHead(nn.Module):
    """Altitude, tilt and the horizontal offset from the two feature maps, the satellite one rotated into the UAV frame.

    Input: the UAV map and the satellite map aligned by the heading
    (:func:`align`), concatenated: (B, 2D, A, R'). Circular convolutions, a
    mean over the radius and angular pooling keep where around the UAV each
    feature lies (forward, behind, left, right), which tilt and the offset
    depend on. With ``scale_shifts > 0`` the :func:`radial_correlation` of the
    two maps, each averaged over each angle pool, over ±``scale_shifts`` radial bins joins
    the MLP's input (the scale of the UAV image against the satellite's in
    each direction; beyond the paper, ``model.scale_shifts``), its window
    centred ``scale_offset`` bins off equal scales. With ``radii`` (the input
    maps' radial size) the MLP keeps each radial position of the convolved
    maps instead of their mean (``model.pose_keep_radius``: near the look point
    and far from it, where a tilted view's scale differs). With ``fine_shifts > 0``
    the same correlation of an earlier trunk layer's maps, finer along the radius,
    over ±``fine_shifts`` of its bins centred ``fine_offset`` off equal scales, joins
    too (``model.fine_scale_layer``: a scale change of a fraction of the last
    layer's 1.41× bins). With ``cond > 0`` the MLP also takes ``cond`` numbers per
    pair (the UAV-only tilt, ``model.tilt_head=uav``). Output: (B, 4 + extra)
    unit-scale (z, θ, r_forward, r_right), then ``extra`` logits (the tilt's
    bins, ``model.tilt_bins``).
    """

    def __init__(
        self,
        in_channels: int,
        angles: int,
        widths: Sequence[int] = (128, 128),
        angle_pool: int = 4,
        hidden: int = 256,
        scale_shifts: int = 0,
        scale_offset: int = 0,
        extra: int = 0,
        radii: int | None = None,
        fine_shifts: int = 0,
        fine_offset: int = 0,
        cond: int = 0,
    ):
        super().__init__()
        if angles % angle_pool:
            raise ConfigError(f"model.pose_angle_pool={angle_pool} must divide model.angles={angles}")
        if scale_shifts < 0:
            raise ConfigError(f"model.scale_shifts={scale_shifts}: must be >= 0 (0 = no radial correlation)")
        if fine_shifts < 0:
            raise ConfigError(f"model.fine_scale_shifts={fine_shifts}: must be >= 0 (0 = no fine radial correlation)")
        layers, c = [], in_channels
        for w in widths:
            layers.append(CircularConv(c, int(w), 3, 2))
            c = int(w)
        self.convs = nn.Sequential(*layers)
        self.keep_radius = radii is not None
        if self.keep_radius:
            for _ in widths:
                radii = strided_radii(radii, 2)  # each conv halves the radius
            c *= radii
        self.angle_pool, self.scale_shifts, self.scale_offset = angle_pool, scale_shifts, scale_offset
        n_scale = (angles // angle_pool) * (2 * scale_shifts + 1) if scale_shifts else 0
        self.scale_norm = nn.BatchNorm1d(n_scale) if n_scale else None
        self.fine_shifts, self.fine_offset = fine_shifts, fine_offset
        n_fine = (angles // angle_pool) * (2 * fine_shifts + 1) if fine_shifts else 0
        self.fine_norm = nn.BatchNorm1d(n_fine) if n_fine else None
        if cond < 0:
            raise ValueError(f"cond={cond}: the count of extra MLP inputs, >= 0")
        self.cond = cond
        self.mlp = nn.Sequential(nn.Linear(c * (angles // angle_pool) + n_scale + n_fine + cond, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 4 + extra))

    def _convolved(self, uav_map: torch.Tensor, sat_aligned: torch.Tensor) -> torch.Tensor:
        """The convolutions of the two maps, concatenated. One UAV map against many crops (a correction, in eval mode)
        takes its half of the first layer once (:meth:`CircularConv.forward_pair`: over a third of the head's products)."""
        n = len(sat_aligned)
        if self.training or uav_map.shape[0] != 1 or n == 1:
            return self.convs(torch.cat([uav_map.expand(n, -1, -1, -1), sat_aligned], 1))
        return self.convs[1:](self.convs[0].forward_pair(uav_map, sat_aligned))

    def _pooled_correlation(self, u: torch.Tensor, v: torch.Tensor, shifts: int, offset: int, norm: nn.Module) -> torch.Tensor:
        """Per angle pool: the two maps averaged over its angles, correlated along the radius, normalised: (B, A/pool·(2S+1))."""
        pool = (self.angle_pool, 1)
        return norm(radial_correlation(F.avg_pool2d(u, pool), F.avg_pool2d(v, pool), shifts, offset).flatten(1))

    def forward(
        self,
        uav_map: torch.Tensor,
        sat_aligned: torch.Tensor,
        uav_fine: torch.Tensor | None = None,
        sat_fine: torch.Tensor | None = None,
        cond: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``uav_fine``, ``sat_fine`` (aligned): an earlier layer's maps, for the fine radial correlation (``fine_shifts > 0``);
        ``cond`` (B, cond): the MLP's extra inputs (``cond > 0``)."""
        x = self._convolved(uav_map, sat_aligned)
        uav_map = uav_map.expand(len(sat_aligned), -1, -1, -1)
        x = x.permute(0, 1, 3, 2).flatten(1, 2) if self.keep_radius else x.mean(-1)  # (B, C·R'', A) or (B, C, A)
        feats = [F.avg_pool1d(x, self.angle_pool).flatten(1)]
        if self.scale_norm is not None:
            feats.append(self._pooled_correlation(uav_map, sat_aligned, self.scale_shifts, self.scale_offset, self.scale_norm))
        if self.fine_norm is not None:
            if uav_fine is None or sat_fine is None:
                raise ValueError("this pose head has a fine radial correlation (model.fine_scale_shifts > 0): pass the earlier layer's maps")
            feats.append(self._pooled_correlation(uav_fine.expand(len(sat_fine), -1, -1, -1), sat_fine, self.fine_shifts, self.fine_offset, self.fine_norm))
        if self.cond:
            if cond is None or cond.shape[-1] != self.cond:
                raise ValueError(f"this pose head takes {self.cond} extra inputs per pair (cond); got {None if cond is None else tuple(cond.shape)}")
            feats.append(cond.expand(len(sat_aligned), -1))
        return self.mlp(torch.cat([f.to(feats[0].dtype) for f in feats], 1)).float()
