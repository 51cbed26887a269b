"""The paper's cap error metrics (Pfaller et al. 2022; ../shared/docs/rom-pipeline.md section 8).

For a cap with reference samples r_t and model values m_t at the same phases of the cycle:
- pressure: delta_t = |m_t - r_t| / mean_t(r)           (normalised by the mean pressure)
- flow:     delta_t = |m_t - r_t| / (max_t r - min_t r)  (normalised by the flow range)
and from delta: average = mean_t delta, maximum = max_t delta, systolic = delta at the sample
of peak inlet flow, diastolic = delta at the sample of minimum inlet flow (both taken from the
reference's inlet flow, into the model). Each metric is averaged over the caps; the inlet's
flow is prescribed, so flow metrics skip it, while its pressure counts.
All functions are pure numpy and return fractions (the report prints percent).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("avg", "max", "sys", "dia")


def pressure_deviation(model: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|model - reference| / mean(reference), per sample (a fraction)."""
    reference = np.asarray(reference, dtype=float)
    return np.abs(np.asarray(model, dtype=float) - reference) / np.mean(reference)


def flow_deviation(model: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|model - reference| / (max(reference) - min(reference)), per sample (a fraction)."""
    reference = np.asarray(reference, dtype=float)
    return np.abs(np.asarray(model, dtype=float) - reference) / np.ptp(reference)


def peak_samples(inlet_flow: np.ndarray) -> tuple[int, int]:
    """(systole, diastole) sample indices: maximum and minimum of the inlet flow into the model."""
    inlet_flow = np.asarray(inlet_flow, dtype=float)
    return int(np.argmax(inlet_flow)), int(np.argmin(inlet_flow))


def summarise(delta: np.ndarray, i_sys: int, i_dia: int) -> dict[str, float]:
    """The four metrics of one cap from its per-sample deviations."""
    delta = np.asarray(delta, dtype=float)
    return {"avg": float(delta.mean()), "max": float(delta.max()), "sys": float(delta[i_sys]), "dia": float(delta[i_dia])}


@dataclass(frozen=True)
class CapErrors:
    """The metrics of every cap and their averages, as fractions.

    Attributes:
        pressure: cap -> {"avg", "max", "sys", "dia"} (the inlet included).
        flow: cap -> the same, outlets only.
        i_sys, i_dia: sample indices of systole and diastole.
    """

    pressure: dict[str, dict[str, float]]
    flow: dict[str, dict[str, float]]
    i_sys: int
    i_dia: int

    def mean(self, quantity: str, kind: str) -> float:
        """The cap average of one metric, ``quantity`` "pressure" or "flow"."""
        per_cap = self.pressure if quantity == "pressure" else self.flow
        return float(np.mean([m[kind] for m in per_cap.values()]))


def cap_errors(
    model_pressure: dict[str, np.ndarray],
    model_flow: dict[str, np.ndarray],
    reference_pressure: dict[str, np.ndarray],
    reference_flow: dict[str, np.ndarray],
    inlet: str,
) -> CapErrors:
    """The paper's metrics for caps sampled at the same times on both sides.

    Keys are reference cap names; the model dicts hold the paired model values under the same
    keys. Flow is positive downstream on both sides (into the model at ``inlet``).
    """
    i_sys, i_dia = peak_samples(reference_flow[inlet])
    pressure = {
        cap: summarise(pressure_deviation(model_pressure[cap], ref), i_sys, i_dia)
        for cap, ref in reference_pressure.items()
    }
    flow = {
        cap: summarise(flow_deviation(model_flow[cap], ref), i_sys, i_dia)
        for cap, ref in reference_flow.items()
        if cap != inlet
    }
    return CapErrors(pressure, flow, i_sys, i_dia)
