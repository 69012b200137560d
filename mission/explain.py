"""Explanations of the fuzzy controllers' decisions and `tetherkite explain`.

An explanation (EXPL, docs/interfaces.md) gives the input memberships as linguistic terms with
degrees, the 5x5 rule activations laid out as Table 1, the strongest rules, the output term and
the crisp value, and a sentence. The words follow the controllers' sign convention
(`tetherkite.mission.controllers`): pitch input 1 = F_x^m - T_x^eq in the heading frame, negative
when the tether pulls harder than at equilibrium; pitch input 2 = dF_x^m/dt, negative when the
pull grows; yaw inputs = -F_y^m and -dF_y^m/dt, positive when the tether pulls (or swings) to the
right.
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from tetherkite.mission.control_config import TERMS, ControllerConfig
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy, FuzzyResult
from tetherkite.mission.fuzzy_rules import TABLE_1, axis_tables, rule_text

WORDS: dict[str, dict[str, dict[str, str]]] = {
    "pitch": {
        "input1": {
            "NL": "the tether pulls much harder than at equilibrium",
            "NM": "the tether pulls harder than at equilibrium",
            "Z": "the tether pulls as at equilibrium",
            "PM": "the tether pulls less than at equilibrium",
            "PL": "the tether pulls much less than at equilibrium",
        },
        "input2": {
            "NL": "the pull is growing fast",
            "NM": "the pull is growing",
            "Z": "the pull is steady",
            "PM": "the pull is easing",
            "PL": "the pull is easing fast",
        },
        "output": {
            "NL": "lean back hard towards the rover",
            "NM": "lean back towards the rover",
            "Z": "hold pitch",
            "PM": "lean away from the rover",
            "PL": "lean hard away from the rover",
        },
    },
    "yaw": {
        "input1": {
            "NL": "the tether pulls hard to the left",
            "NM": "the tether pulls to the left",
            "Z": "the tether pulls straight back",
            "PM": "the tether pulls to the right",
            "PL": "the tether pulls hard to the right",
        },
        "input2": {
            "NL": "the pull is swinging left fast",
            "NM": "the pull is swinging left",
            "Z": "the pull is not swinging",
            "PM": "the pull is swinging right",
            "PL": "the pull is swinging right fast",
        },
        "output": {
            "NL": "turn hard to the right",
            "NM": "turn to the right",
            "Z": "hold heading",
            "PM": "turn to the left",
            "PL": "turn hard to the left",
        },
    },
}


def sentence(axis: str, t1: str, d1: float, t2: str, d2: float, out_term: str) -> str:
    """One sentence from the dominant terms, e.g. '... (PL 0.8) but ... (NL 0.6): hold pitch (Z)'.

    'but' when the rate overrules what the force alone (row Z of Table 1) would do.
    """
    w = WORDS[axis]
    conj = "and" if TABLE_1["Z"][t1] == out_term else "but"
    return (
        f"{w['input1'][t1]} ({t1} {d1:.1f}) {conj} {w['input2'][t2]} ({t2} {d2:.1f}): "
        f"{w['output'][out_term]} ({out_term})"
    )


def explain(compiled: CompiledFuzzy, result: FuzzyResult, raw_inputs=None, top: int = 3) -> dict:
    """The EXPL dict of docs/interfaces.md for one evaluation (``CompiledFuzzy.evaluate_full``);
    ``raw_inputs``: the inputs before clipping (the clipped ones if None)."""
    x = result.inputs if raw_inputs is None else raw_inputs
    terms1, terms2, out_terms = compiled.terms1, compiled.terms2, compiled.out_terms
    mu1, mu2, firing = result.mu1.tolist(), result.mu2.tolist(), result.firing.tolist()
    # Table 1's layout: row = input 2 term, column = input 1 term, cell = that rule's firing
    activation = np.zeros((len(terms2), len(terms1)))
    activation[compiled.rule_in2, compiled.rule_in1] = result.firing
    strongest = sorted(range(len(firing)), key=firing.__getitem__, reverse=True)[:top]  # stable
    # the dominant terms: the first of the largest memberships
    k1, k2 = mu1.index(max(mu1)), mu2.index(max(mu2))
    at_output = compiled.output_memberships(result.output).tolist()
    out_term = out_terms[at_output.index(max(at_output))]
    return {
        "inputs": [float(x[0]), float(x[1])],
        "memberships": {
            "input1": dict(zip(terms1, mu1, strict=True)),
            "input2": dict(zip(terms2, mu2, strict=True)),
        },
        "activation": activation.tolist(),
        "top_rules": [
            {
                "rule": rule_text(terms1[compiled.rule_in1[r]], terms2[compiled.rule_in2[r]]),
                "strength": firing[r],
            }
            for r in strongest
        ],
        "output_sets": dict(zip(out_terms, result.cuts.tolist(), strict=True)),
        "output_term": out_term,
        "output": float(result.output),
        "sentence": sentence(compiled.name, terms1[k1], mu1[k1], terms2[k2], mu2[k2], out_term),
    }


def format_text(expl: dict, axis: str, unit: str) -> str:
    """Human-readable report for the terminal."""
    lines = [
        f"axis: {axis}",
        f"inputs: input1 = {expl['inputs'][0]:+.4g}, input2 = {expl['inputs'][1]:+.4g}",
    ]
    for name in ("input1", "input2"):
        mem = "  ".join(f"{t} {d:.3f}" for t, d in expl["memberships"][name].items())
        lines.append(f"memberships {name}: {mem}")
    lines.append("rules fired (strongest first):")
    lines += [f"  {r['strength']:.3f}  {r['rule']}" for r in expl["top_rules"]]
    lines.append("activation grid (rows input2, columns input1; cell = strength -> output):")
    lines.append("        " + "".join(f"{t:>12}" for t in TERMS))
    for i, t2 in enumerate(TERMS):
        cells = "".join(
            f"{expl['activation'][i][j]:>8.3f} {TABLE_1[t2][t1]:<3}" for j, t1 in enumerate(TERMS)
        )
        lines.append(f"  {t2:<5} {cells}")
    sets = "  ".join(f"{t} {c:.3f}" for t, c in expl["output_sets"].items())
    lines.append(f"output sets: {sets}")
    lines.append(f"output: {expl['output']:+.6g} {unit} ({expl['output_term']})")
    lines.append(f"sentence: {expl['sentence']}")
    return "\n".join(lines)


def _load_config(path: str | None) -> ControllerConfig:
    if path is None:
        return ControllerConfig()
    from tetherkite.common.config_errors import validate  # one line naming the field

    data = tomllib.loads(Path(path).read_text())
    return validate(path, ControllerConfig, data.get("controller", {}), ("controller",))


def main(argv: list[str] | None = None) -> int:
    from tetherkite.common import cli_options

    parser = cli_options.parser(
        "tetherkite explain",
        "Explain the fuzzy force-feedback controller's decision for given inputs. "
        "Pitch: --force is input 1 = F_x^m - T_x^eq [N] in the drone's heading frame (negative "
        "when the tether pulls harder than at equilibrium), --rate is input 2 = dF_x^m/dt "
        "[N/s] (negative when the pull grows). Yaw: --force is -F_y^m [N] (positive when the "
        "tether pulls to the right), --rate is -dF_y^m/dt [N/s].",
    )
    parser.add_argument("--axis", choices=("pitch", "yaw"), default="pitch")
    parser.add_argument("--force", type=cli_options.number(), required=True, help="input 1, N")
    parser.add_argument("--rate", type=cli_options.number(), required=True, help="input 2, N/s")
    parser.add_argument(
        "--config", type=cli_options.path, help="a scenario TOML whose [controller] table to use"
    )
    parser.add_argument("--json", action="store_true", help="print the EXPL dict as JSON")
    args = parser.parse_args(argv)
    try:
        cfg = _load_config(args.config)
    except (OSError, ValueError) as exc:
        print(f"tetherkite explain: --config: {exc}", file=sys.stderr)
        return 2
    compiled = CompiledFuzzy(axis_tables(args.axis, getattr(cfg, args.axis)))
    expl = explain(compiled, compiled.evaluate_full(args.force, args.rate), (args.force, args.rate))
    if args.json:
        print(json.dumps(expl))
    else:
        unit = "rad" if args.axis == "pitch" or cfg.yaw_mode == "angle" else "rad/s"
        print(format_text(expl, args.axis, unit))
    return 0


if __name__ == "__main__":
    sys.exit(main())
