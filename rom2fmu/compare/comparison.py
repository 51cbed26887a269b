"""One comparison: a ROM's cap waveforms against a reference (3D caps or another ROM)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rom2fmu.compare.caps import NetworkCaps, match_caps, read_mapping, read_network_caps
from rom2fmu.compare.metrics import CapErrors, cap_errors
from rom2fmu.compare.reference import read_reference
from rom2fmu.compare.results import read_results
from rom2fmu.compare.waveforms import CapWaveforms
from rom2fmu.errors import InputError


@dataclass(frozen=True)
class Comparison:
    """Everything a report shows.

    Attributes:
        reference: the reference waveforms at their own sample times (downstream flow sign).
        model: the model's last cycle at its own samples, under its own cap names.
        pairs: reference cap -> model cap.
        errors: the metrics, keyed by reference cap.
        pairing: how the caps were paired (for the report).
        notes: what the readers assumed (sign convention, period), for the report.
        labels: reference cap -> readable label, where the reference gives one.
    """

    reference: CapWaveforms
    model: CapWaveforms
    pairs: dict[str, str]
    errors: CapErrors
    pairing: str
    notes: tuple[str, ...]
    labels: dict[str, str]


def compare_waveforms(
    model: CapWaveforms,
    reference: CapWaveforms,
    pairs: dict[str, str],
    *,
    pairing: str = "",
    labels: dict[str, str] | None = None,
    notes: tuple[str, ...] = (),
) -> Comparison:
    """Compute the paper's metrics of ``model`` against ``reference`` for paired caps.

    The model is interpolated at the phases ``reference.time_s % model.period_s`` (no shift).
    """
    for cap in reference.caps:
        if not reference.pressure[cap].mean() > 0:
            raise InputError(f"{reference.source}: pressure.{cap}: mean is not positive; the pressure metric "
                             "divides by it (give absolute pressure)")
        if cap != reference.inlet and not np.ptp(reference.flow[cap]) > 0:
            raise InputError(f"{reference.source}: flow.{cap}: constant flow; the flow metric divides by its "
                             "range (give a pulsatile reference)")
    if abs(model.period_s - reference.period_s) > 0.01 * model.period_s:
        notes = notes + (
            f"the reference states a period of {reference.period_s:.6g} s, the model's is {model.period_s:.6g} s: "
            "phases are taken modulo the model's period",
        )
    sampled = model.at_times(reference.time_s)
    missing = [m for r, m in pairs.items() if r != reference.inlet and m not in sampled.flow]
    if missing:
        raise InputError(f"{model.source}: caps {', '.join(missing)}: no flow in the results; record every outlet flow")
    errors = cap_errors(
        {r: sampled.pressure[m] for r, m in pairs.items()},
        {r: sampled.flow[m] for r, m in pairs.items() if m in sampled.flow},
        {r: reference.pressure[r] for r in reference.caps},
        {r: reference.flow[r] for r in reference.caps},
        reference.inlet,
    )
    return Comparison(reference, model, dict(pairs), errors, pairing,
                      tuple(reference.notes) + tuple(model.notes) + notes, labels or {})


def compare_files(
    results: str | Path,
    reference: str | Path,
    *,
    network: str | Path | None = None,
    mapping: str | Path | None = None,
    reference_network: str | Path | None = None,
    period_s: float | None = None,
) -> Comparison:
    """Compare a result file with a reference file.

    ``reference`` is a CAPS.json (3D caps) or another ROM's result CSV (then with
    ``reference_network`` for a 0D one); ``mapping`` a JSON/YAML file model cap -> reference cap.
    """
    net = read_network_caps(network) if network is not None else None
    if Path(reference).suffix.lower() == ".json":
        ref = read_reference(reference)
        ref_waveforms, rcr_by_cap, labels = ref.waveforms, ref.rcr_by_cap, ref.labels
        period = period_s or ref.period_s or ref_waveforms.period_s
    else:
        ref_net = read_network_caps(reference_network) if reference_network is not None else None
        ref_waveforms = read_results(reference, ref_net, period_s)
        rcr_by_cap = ref_net.rcr_values if ref_net is not None else {}
        labels, period = {}, period_s or ref_waveforms.period_s
    model = read_results(results, net, period)
    pairs, pairing = _pairs(model, ref_waveforms, net, mapping, rcr_by_cap)
    return compare_waveforms(model, ref_waveforms, pairs, pairing=pairing, labels=labels)


def _pairs(
    model: CapWaveforms,
    reference: CapWaveforms,
    network: NetworkCaps | None,
    mapping: str | Path | None,
    rcr_by_cap: dict,
) -> tuple[dict[str, str], str]:
    pairs, how = match_caps(
        model.caps, model.inlet, reference.caps, reference.inlet,
        reference_source=reference.source,
        mapping=read_mapping(mapping) if mapping is not None else None,
        mapping_source=str(mapping),
        model_rcr=network.rcr_values if network is not None else None,
        rcr_by_cap=rcr_by_cap,
    )
    if pairs.get(reference.inlet, model.inlet) != model.inlet:
        raise InputError(
            f"{mapping or reference.source}: inlet: the reference inlet {reference.inlet!r} is paired with "
            f"{pairs[reference.inlet]!r}, not with the model's inlet {model.inlet!r}; pair inlet with inlet"
        )
    return pairs, how
