"""A camera network's biases, fitted on validation pairs and taken off its estimates (``geoloc.network_bias``).

Beyond the paper. A camera network errs by more than noise: on cpu_film's validation pairs the hybrid puts the
camera 3.6 m too low and tilts it 1.8° too far where it estimates a tilt of 10-30°, the tilts a paper flight holds.
The filter averages a flight's noise away but keeps such a bias, and a tilt 1° off moves the camera that a look
point places by ``h / cos²θ`` × 1°, about 3.4 m at 150 m. The biases are the means of the estimate less the truth
over the validation pairs whose *estimated* tilt lies within ``half_width_deg`` of each of ``at_tilt_deg`` (what a
flight knows is its estimate, not the truth), interpolated linearly between them and held beyond.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xview.errors import ConfigError

#: The estimated tilts the biases are fitted at, deg (the datasets' tilts run 0-45°), and each one's half window.
AT_TILT_DEG = (5.0, 15.0, 25.0, 35.0, 45.0)
HALF_WIDTH_DEG = 5.0
#: Fewer validation pairs than this in a window: that window takes the mean bias of all of them.
MIN_PAIRS = 10


@dataclass(frozen=True)
class NetworkBias:
    """One camera network's altitude and tilt biases at the estimated tilts ``at_tilt_deg`` (metres, degrees)."""

    at_tilt_deg: tuple[float, ...]
    z_m: tuple[float, ...]
    tilt_deg: tuple[float, ...]

    @classmethod
    def from_config(cls, name: str, given: Any) -> "NetworkBias":
        """``geoloc.network_bias.<name>``: {at_tilt_deg: [...], z_m: [...], tilt_deg: [...]}, each the same length; a ConfigError naming the key otherwise."""
        key = f"geoloc.network_bias.{name}"
        if not isinstance(given, Mapping) or set(given) != {"at_tilt_deg", "z_m", "tilt_deg"}:
            raise ConfigError(f"{key}={given!r}: give {{at_tilt_deg: [...], z_m: [...], tilt_deg: [...]}} (python -m xview.geoloc.calibration fits them)")
        values = {}
        for field in ("at_tilt_deg", "z_m", "tilt_deg"):
            v = given[field]
            try:
                vals = () if isinstance(v, (str, Mapping)) else tuple(float(x) for x in v)
            except (TypeError, ValueError):
                vals = ()
            if not vals or not all(math.isfinite(x) for x in vals):
                raise ConfigError(f"{key}.{field}={v!r}: give a list of finite numbers")
            values[field] = vals
        at = values["at_tilt_deg"]
        if len({len(v) for v in values.values()}) != 1 or any(b <= a for a, b in zip(at, at[1:])):
            raise ConfigError(f"{key}: at_tilt_deg must increase, and z_m and tilt_deg give one bias at each of its tilts")
        return cls(at, values["z_m"], values["tilt_deg"])

    def apply(self, rel: np.ndarray, tilt_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions relative to their crops (k, 3) and tilts (k,) with the biases at each estimated tilt taken off; a tilt
        stays >= 0 (from nadir: a negative one would turn the look offset about)."""
        rel, tilt = np.array(rel, dtype=np.float64), np.asarray(tilt_deg, dtype=np.float64)
        rel[:, 2] -= np.interp(tilt, self.at_tilt_deg, self.z_m)
        return rel, np.maximum(tilt - np.interp(tilt, self.at_tilt_deg, self.tilt_deg), 0.0)

    def as_config(self) -> dict[str, list[float]]:
        return {"at_tilt_deg": list(self.at_tilt_deg), "z_m": list(self.z_m), "tilt_deg": list(self.tilt_deg)}


def per_network(geoloc_cfg: Mapping[str, Any], key: str, networks: Sequence[str], example: str) -> dict[str, Any]:
    """``geoloc.<key>``, a mapping of camera network (one of ``networks``) to its own value, as given (absent or null: {});
    a ConfigError naming the key where it is not a mapping or names another network. Each value is the caller's to check."""
    given = geoloc_cfg.get(key)
    if given is None:
        return {}
    if not isinstance(given, Mapping):
        raise ConfigError(f"geoloc.{key}={given!r}: give a mapping of camera network to its value, e.g. {example}")
    unknown = [n for n in given if n not in networks]
    if unknown:
        raise ConfigError(f"geoloc.{key}.{unknown[0]}: not a camera network; use any of {list(networks)}")
    return {str(n): v for n, v in given.items()}


def network_bias(geoloc_cfg: Mapping[str, Any], networks: Sequence[str]) -> dict[str, NetworkBias]:
    """``geoloc.network_bias``: camera network (one of ``networks``) -> its :class:`NetworkBias` (absent or null: none)."""
    given = per_network(geoloc_cfg, "network_bias", networks, "{hybrid: {at_tilt_deg: [...], z_m: [...], tilt_deg: [...]}}")
    return {n: NetworkBias.from_config(n, v) for n, v in given.items()}


def fit_bias(tilt_hat: np.ndarray, tilt_true: np.ndarray, z_hat: np.ndarray, z_true: np.ndarray) -> NetworkBias:
    """The biases of a network's estimates over pairs (their estimated and true tilts, deg, and altitudes, m): the mean
    estimate less the truth in each window of the estimated tilt about :data:`AT_TILT_DEG`."""
    th, tt, zh, zt = (np.asarray(a, dtype=np.float64) for a in (tilt_hat, tilt_true, z_hat, z_true))
    if not (th.shape == tt.shape == zh.shape == zt.shape) or th.ndim != 1 or len(th) < MIN_PAIRS:
        raise ValueError(f"fit_bias: give four equal 1-D arrays of at least {MIN_PAIRS} pairs")
    z_bias, tilt_bias = [], []
    for at in AT_TILT_DEG:
        m = np.abs(th - at) <= HALF_WIDTH_DEG
        m = m if m.sum() >= MIN_PAIRS else np.ones_like(m)
        z_bias.append(round(float(np.mean(zh[m] - zt[m])), 2))
        tilt_bias.append(round(float(np.mean(th[m] - tt[m])), 2))
    return NetworkBias(AT_TILT_DEG, tuple(z_bias), tuple(tilt_bias))


def fit_bias_from_pairs(pairs_csv, labels_csv) -> NetworkBias:
    """:func:`fit_bias` over evaluate.py's ``pairs_<network>_<split>.csv`` and the split's ``labels.csv`` (their ``pair_id`` joined)."""
    from xview.errors import DataError
    from xview.io import read_csv

    labels = {r["pair_id"]: r for r in read_csv(labels_csv)}
    pairs = read_csv(pairs_csv)
    missing = [p["pair_id"] for p in pairs if p["pair_id"] not in labels]
    if missing:
        raise DataError(f"{pairs_csv}: pair {missing[0]} is not in {labels_csv}; fit on the split evaluate.py ran")
    col = lambda rows, key: np.array([float(r[key]) for r in rows])  # noqa: E731
    truth = [labels[p["pair_id"]] for p in pairs]
    return fit_bias(col(pairs, "tilt_hat"), col(truth, "tilt_deg"), col(pairs, "rel_z_hat"), col(truth, "rel_z"))


def bias_override(fits: Mapping[str, NetworkBias]) -> str:
    """The ``geoloc.network_bias=`` override of simulate_flight.py for fitted biases (network -> :class:`NetworkBias`)."""

    def seq(v):
        return "[" + ",".join(f"{x:g}" for x in v) + "]"

    inner = ",".join(f"{n}:{{at_tilt_deg:{seq(b.at_tilt_deg)},z_m:{seq(b.z_m)},tilt_deg:{seq(b.tilt_deg)}}}" for n, b in sorted(fits.items()))
    return f"geoloc.network_bias={{{inner}}}"


def flight_check(fits: Mapping[str, NetworkBias], runs: Sequence[str]) -> str:
    """A markdown table: each flight run's (simulate_flight.py's corrections.csv) mean altitude and tilt errors of each
    network's fixes, as the fixes were and with the fitted biases taken off them, to see whether pairs' biases carry to a flight.
    Read the fixes of a run made without ``geoloc.network_bias``."""
    from pathlib import Path

    from xview.io import read_csv

    rows = ["| flight run | network | fixes | altitude error m: as fixed / biases off | tilt error °: as fixed / biases off |", "|---|---|---|---|---|"]
    means: dict[str, list[np.ndarray]] = {}
    for run in runs:
        log = read_csv(Path(run) / "corrections.csv")
        for name, bias in sorted(fits.items()):
            fixes = [r for r in log if r["variant"] == f"vo_{name}" and all(np.isfinite(float(r[k])) for k in ("z_est", "tilt_est"))]
            if not fixes:
                continue
            z_est, z_true, tilt_est, tilt_true = (np.array([float(r[key]) for r in fixes]) for key in ("z_est", "z_true", "tilt_est", "tilt_true"))
            dz, dt = z_est - z_true, tilt_est - tilt_true
            dz_off = dz - np.interp(tilt_est, bias.at_tilt_deg, bias.z_m)
            dt_off = dt - np.interp(tilt_est, bias.at_tilt_deg, bias.tilt_deg)
            rows.append(f"| {run} | {name} | {len(fixes)} | {dz.mean():+.2f} / {dz_off.mean():+.2f} | {dt.mean():+.2f} / {dt_off.mean():+.2f} |")
            means.setdefault(name, []).append(np.array([dz.mean(), dz_off.mean(), dt.mean(), dt_off.mean()]))
    for name, per_flight in sorted(means.items()):  # each flight weighs the same, whatever its length
        m = np.mean(per_flight, axis=0)
        rows.append(f"| mean of the {len(per_flight)} flights | {name} | | {m[0]:+.2f} / {m[1]:+.2f} | {m[2]:+.2f} / {m[3]:+.2f} |")
    return "\n".join(rows) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m xview.geoloc.calibration <network>=<pairs_csv> ... --labels <labels.csv> [--flights RUN ...]``: print
    the override, and with ``--flights`` what the biases do to those flights' fixes (:func:`flight_check`)."""
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("pairs", nargs="+", help="network=pairs csv of evaluate.py on the validation split, e.g. hybrid=outputs/evaluate/pairs_hybrid_val.csv")
    p.add_argument("--labels", required=True, help="the split's labels.csv, e.g. data/cpu_film/val/labels.csv")
    p.add_argument("--flights", nargs="*", default=[], help="simulate_flight.py run folders (made without geoloc.network_bias) whose fixes to check")
    a = p.parse_args(argv)
    fits = {}
    for item in a.pairs:
        name, sep, path = item.partition("=")
        if not sep:
            p.error(f"{item}: give network=path")
        fits[name] = fit_bias_from_pairs(path, a.labels)
    print(bias_override(fits))
    if a.flights:
        print("\n" + flight_check(fits, a.flights), end="")


if __name__ == "__main__":
    main()
