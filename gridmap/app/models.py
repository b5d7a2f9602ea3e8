"""`gridmap models`: every registered theory, its fusions, parameters, layers and source."""

from __future__ import annotations

from dataclasses import fields

from ..models.registry import THEORIES


def describe_theories() -> list[str]:
    lines: list[str] = []
    for spec in THEORIES.values():
        lines.append(f"{spec.name}: {spec.summary}")
        lines.append(f"  equations: {spec.equation}")
        lines.append(f"  source: {spec.source}")
        for fuse in spec.fusions:
            theory = spec.make(fuse)
            fusion = theory.fusion
            kind = "order-free" if fusion.order_free else "scan by scan, in time order"
            lines.append(f"  --fuse {fuse}{' (default)' if fuse == spec.fusions[0] else ''}: {fusion.summary or kind}")
            params = {p.name: p for p in type(theory.options).PARAMS}
            values = theory.options.as_dict()
            for field in fields(theory.options):
                param = params.get(field.name)
                default = values[field.name]
                if default is None:
                    shown = "the grid's resolution"
                elif isinstance(default, bool):
                    shown = str(default).lower()
                else:
                    shown = f"{default:g}" if isinstance(default, float) else str(default)
                if param is None:
                    lines.append(f"      {field.name} = {shown}")
                    continue
                unit = f" {param.unit}" if param.unit else ""
                lines.append(f"      {field.name} = {shown}{unit}  in {param.bounds()}: {param.help}")
            lines.append(f"      layers: {_layers(theory)}; map layer {theory.map_layer}")
    return lines


def _layers(theory: object) -> str:
    import numpy as np

    probe = {name: np.full((1, 1), 0.5) for name in theory.layers}  # type: ignore[attr-defined]
    return ", ".join(theory.outputs(probe))  # type: ignore[attr-defined]
