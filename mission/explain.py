"""Explanations of the fuzzy controllers' decisions (issue 4, item 5) and `tetherkite explain`.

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
import json.encoder
import math
import sys
import tomllib
from bisect import bisect_right
from collections.abc import Mapping
from pathlib import Path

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
    """The EXPL dict of docs/interfaces.md for one evaluation.

    Plain-float lists instead of numpy on 5- and 25-element arrays (the same IEEE operations, so
    the same numbers as the array form)."""
    x = result.inputs if raw_inputs is None else tuple(float(v) for v in raw_inputs)
    return explain_parts(
        compiled,
        x,
        result.mu1.tolist(),
        result.mu2.tolist(),
        result.firing.tolist(),
        result.cuts.tolist(),
        float(result.output),
        top,
    )


def _decision(compiled: CompiledFuzzy, mu1, mu2, firing, output: float, top: int):
    """(the top rules' indices, the output term, the sentence) of one evaluation."""
    # stable descending order, as np.argsort(-firing, kind="stable") (reverse keeps stability)
    order = sorted(range(len(firing)), key=firing.__getitem__, reverse=True)[:top]
    # each dominant term is the first of the largest, as max(range(n), key=mu.__getitem__)
    mu_out = _output_memberships(compiled, output)
    out_term = compiled.out_terms[mu_out.index(max(mu_out))]
    k1 = mu1.index(max(mu1))
    k2 = mu2.index(max(mu2))
    text = sentence(
        compiled.name, compiled.terms1[k1], mu1[k1], compiled.terms2[k2], mu2[k2], out_term
    )
    return order, out_term, text


def _activation(compiled: CompiledFuzzy, firing: list[float]) -> list[list[float]]:
    """Table 1's layout: row = input 2 term, column = input 1 term, cell = that rule's firing."""
    activation = [[0.0] * len(compiled.terms1) for _ in compiled.terms2]
    for (i2, i1), f in zip(_rule_pairs(compiled), firing, strict=True):
        activation[i2][i1] = f
    return activation


def explain_parts(
    compiled: CompiledFuzzy, x, mu1, mu2, firing, cuts, output: float, top: int = 3
) -> dict:
    """The EXPL dict from an evaluation's plain-float parts (``CompiledFuzzy.parts``): raw
    inputs ``x``, memberships, rule firings, output-term cuts and the crisp output."""
    terms1, terms2 = compiled.terms1, compiled.terms2
    pairs = _rule_pairs(compiled)
    order, out_term, text = _decision(compiled, mu1, mu2, firing, output, top)
    return {
        "inputs": [float(x[0]), float(x[1])],
        "memberships": {
            "input1": dict(zip(terms1, mu1, strict=True)),
            "input2": dict(zip(terms2, mu2, strict=True)),
        },
        "activation": _activation(compiled, firing),
        "top_rules": [
            {"rule": rule_text(terms1[pairs[r][1]], terms2[pairs[r][0]]), "strength": firing[r]}
            for r in order
        ],
        "output_sets": dict(zip(compiled.out_terms, cuts, strict=True)),
        "output_term": out_term,
        "output": output,
        "sentence": text,
    }


def explain_json(
    compiled: CompiledFuzzy, x, mu1, mu2, firing, cuts, output: float, top: int = 3
) -> str | None:
    """``explain_parts(...)`` as the compact JSON text the run log writes (separators "," and
    ":", ASCII), the same bytes as ``json`` encoding the dict, or None where that would not hold
    (a non-finite number, which the log writes as null; repeated term names).

    Built from a template per system: of its ~50 numbers only ~13 differ (each activation is a
    membership), so each distinct float is formatted once."""
    tpl = _json_template(compiled, top)
    if tpl is None:
        return None
    template, rule_json, cell_rule = tpl
    order, out_term, text = _decision(compiled, mu1, mu2, firing, output, top)
    # the activation grid row by row: each cell its rule's firing, 0.0 where no rule is
    head = [float(x[0]), float(x[1]), *mu1, *mu2, *map([*firing, 0.0].__getitem__, cell_rule)]
    tops = list(map(firing.__getitem__, order))
    uniq = {*head, *tops, *cuts, output}  # the numbers in the text's order: the same set
    if not math.isfinite(sum(uniq)):
        return None  # NaN or inf (or an overflowing sum): the caller encodes the dict
    memo = dict(zip(uniq, map(repr, uniq), strict=True))
    get = memo.__getitem__
    if 0.0 in memo:  # 0.0 and -0.0 are one key: each zero keeps its own sign

        def get(v, memo=memo):
            return repr(v) if v == 0.0 else memo[v]

    args = list(map(get, head))
    for r, f in zip(order, tops, strict=True):
        args += (rule_json[r], get(f))
    args += map(get, cuts)
    args += (_ENC(out_term), get(output), _ENC(text))
    return template % tuple(args)


# json's own string encoder (its C one, ensure_ascii as json.dumps): the same bytes
_ENC = json.encoder.encode_basestring_ascii


def _json_template(compiled: CompiledFuzzy, top: int):
    """(%-template of the EXPL JSON with a slot per number and string, each rule's JSON text,
    each activation cell's rule),
    cached on the compiled system; None if a dict of the EXPL would merge repeated term names."""
    cache = compiled.__dict__.setdefault("_explain_json", {})
    if top in cache:
        return cache[top]
    terms1, terms2, out_terms = compiled.terms1, compiled.terms2, compiled.out_terms
    pairs = _rule_pairs(compiled)
    if any(len(set(t)) != len(t) for t in (terms1, terms2, out_terms)):
        cache[top] = None
        return None

    def key(t: str) -> str:
        return _ENC(t).replace("%", "%%") + ":%s"

    n_top = len(range(len(pairs))[:top])  # as many as explain's [:top] keeps
    row = "[" + ",".join(["%s"] * len(terms1)) + "]"
    template = "".join(
        [
            '{"inputs":[%s,%s],"memberships":{"input1":{',
            ",".join(map(key, terms1)),
            '},"input2":{',
            ",".join(map(key, terms2)),
            '}},"activation":[',
            ",".join([row] * len(terms2)),
            '],"top_rules":[',
            ",".join(['{"rule":%s,"strength":%s}'] * n_top),
            '],"output_sets":{',
            ",".join(map(key, out_terms)),
            '},"output_term":%s,"output":%s,"sentence":%s}',
        ]
    )
    rule_json = [_ENC(rule_text(terms1[i1], terms2[i2])) for i2, i1 in pairs]
    # per grid cell (row-major) the rule whose firing it shows, as _activation fills it (the
    # last rule of a cell wins); len(pairs) stands for no rule (0.0)
    cell_rule = [len(pairs)] * (len(terms1) * len(terms2))
    for r, (i2, i1) in enumerate(pairs):
        cell_rule[i2 * len(terms1) + i1] = r
    cache[top] = (template, rule_json, cell_rule)
    return cache[top]


class TickExplanation(Mapping):
    """{"pitch": EXPL, "yaw": EXPL} of one control tick, computed when first read.

    The controller keeps what each axis's explanation follows from (the compiled system, its raw
    inputs and crisp output): the explanation costs nothing inside the tick, and the run log
    writes its JSON text after the tick (:meth:`json_lines`) from the same numbers the dict has
    (``CompiledFuzzy.parts``: those of ``evaluate_full``)."""

    __slots__ = ("_axes", "_dict", "top")

    def __init__(self, axes: dict[str, tuple], top=3):
        """``axes``: per axis (compiled system, raw inputs, crisp output[, its ``parts``])."""
        self._axes = axes
        self._dict: dict | None = None
        self.top = top

    def _parts(self, name: str):
        axis = self._axes[name]
        compiled, (x1, x2), output = axis[:3]
        # the parts the controller already has (``CompiledFuzzy.evaluate_parts``), else computed
        _, _, mu1, mu2, firing, cuts = axis[3] if len(axis) > 3 else compiled.parts(x1, x2)
        return compiled, (x1, x2), mu1, mu2, firing, cuts, output

    def _built(self) -> dict:
        if self._dict is None:
            self._dict = {name: explain_parts(*self._parts(name), self.top) for name in self._axes}
        return self._dict

    def __getitem__(self, name: str) -> dict:
        return self._built()[name]

    def __iter__(self):
        return iter(self._axes)

    def __len__(self) -> int:
        return len(self._axes)

    def __contains__(self, name) -> bool:  # without building the dicts (Mapping's reads one)
        return name in self._axes

    def __repr__(self) -> str:
        return f"TickExplanation({self._built()!r})"

    def json_text(self, name: str) -> str | None:
        """Axis ``name``'s EXPL as the run log's JSON text (:func:`explain_json`), or None."""
        return explain_json(*self._parts(name), self.top)


def _rule_pairs(compiled: CompiledFuzzy) -> list[tuple[int, int]]:
    """(input 2 term, input 1 term) of each rule, cached on the compiled system."""
    pairs = compiled.__dict__.get("_explain_pairs")
    if pairs is None:
        pairs = list(zip(compiled.rule_in2.tolist(), compiled.rule_in1.tolist(), strict=True))
        compiled.__dict__["_explain_pairs"] = pairs
    return pairs


def _output_memberships(compiled: CompiledFuzzy, x: float) -> list[float]:
    """Each output term's sampled MF linearly interpolated at x, as
    ``CompiledFuzzy._interp_rows`` does for one point (index clipped to the end intervals)."""
    cache = compiled.__dict__.get("_explain_out")
    if cache is None:
        cache = (compiled.uo.tolist(), compiled.mfo.tolist())
        compiled.__dict__["_explain_out"] = cache
    u, rows = cache
    j = min(max(bisect_right(u, x) - 1, 0), len(u) - 2)
    t = (x - u[j]) / (u[j + 1] - u[j])
    return [r[j] + t * (r[j + 1] - r[j]) for r in rows]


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
