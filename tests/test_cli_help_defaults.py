"""Every default that ``--help`` prints is the default the command uses (issue 22, item 2).

The test walks every sub-command's parser. An option with a value default whose help mentions
"default" must print that value right after the word (formatted as argparse formats the help, so
``%(default)s`` counts). An option whose default is None (resolved later, from the scenario or the
library) and whose help names a value is checked against where that value really comes from, in
RESOLVED below; one that names no value (the scenario's, all cores) is listed in WORDS with why.
A new option of either kind that is in neither table fails the test.
"""
import argparse
import math
import re

import pytest


def _walk(parser, path=()):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _walk(sub, path + (name,))
        elif a.help and a.help is not argparse.SUPPRESS:
            yield " ".join(path), parser, a


def _help_text(parser, action) -> str:
    return parser._get_formatter()._expand_help(action)


def _said_default(text):
    m = re.search(r"\bdefault:?\s+([^\s;,)]+)", text)
    return None if m is None else m.group(1).rstrip(".")


def _as_text(v) -> set:
    if isinstance(v, float):
        return {f"{v:g}", repr(v)}
    if isinstance(v, str):
        return {v, v.split(",")[0], v.rstrip("/") + "/"}
    return {str(v)}


def _resolved():
    from avc.scenario import load_scenario
    from avc.studies.absorber_rotor import DEFAULT_MESH_HZ
    from avc.studies.fxlms import DEFAULT_TAPS
    from controllers.fxlms import FxLMSConfig

    scn = load_scenario()
    mu_fraction = FxLMSConfig(form="narrowband").mu_fraction
    return {
        ("concepts", "--f-min-hz"): f"{scn.study.f_min_hz:g}",
        ("concepts", "--f-max-hz"): f"{scn.study.f_max_hz:g}",
        ("concepts", "--points"): str(scn.study.points),
        ("paths", "--f-min-hz"): f"{scn.study.f_min_hz:g}",
        ("paths", "--f-max-hz"): f"{scn.study.f_max_hz:g}",
        ("paths", "--points"): str(scn.study.points),
        ("fxlms", "--taps"): str(DEFAULT_TAPS),
        ("noise", "--taps"): str(DEFAULT_TAPS),
        ("concepts", "--variant"): scn.study.variant,
        ("parametric", "--variant"): scn.study.variant,
        ("fxlms", "--mu"): f"{mu_fraction:g}",
        ("absorber rotor", "--target-mode"): scn.absorber_on_rotor.target_mode,
        ("concepts", "--effort"): "force",
        ("absorber rotor", "--mesh-hz"): ",".join(f"{f:g}" for f in DEFAULT_MESH_HZ),
    }


# None defaults whose help names no value to compare (the reason in words)
WORDS = {
    "--scenario": "the built-in scenario, named in words",
    ("fxlms", "--variant"): "the scenario's",
    ("noise", "--variant"): "the scenario's",
    ("sweep", "--workers"): "all cores",
    ("sweep", "--out"): "a folder named after the spec",
    "--out": "none (no files) or a folder name",
    ("fxlms", "--model-file"): "none: the model --model names",
    "--json": "a flag: the summary text without it",
    ("concepts", "--concepts"): "all of them (the default lists every concept)",
}


def test_every_printed_default_is_the_default_used():
    from avc.cli import build_parser

    resolved = _resolved()
    wrong, unknown = [], []
    for cmd, parser, a in _walk(build_parser()):
        flag = a.option_strings[0] if a.option_strings else a.dest
        text = _help_text(parser, a)
        said = _said_default(text)
        if said is None:
            continue
        if (cmd, flag) in WORDS:
            continue
        if a.default is None or isinstance(a.default, bool):
            if (cmd, flag) in resolved:
                if said != resolved[(cmd, flag)] and resolved[(cmd, flag)] not in text:
                    wrong.append(f"{cmd} {flag}: help says {said!r}, the default used is {resolved[(cmd, flag)]!r}")
            elif (cmd, flag) not in WORDS and flag not in WORDS and not isinstance(a.default, bool):
                unknown.append(f"{cmd} {flag}: help says default {said!r}; add where it comes from to RESOLVED")
            continue
        if isinstance(a.default, float) and math.isinf(a.default):
            ok = said.startswith("inf")
        else:
            ok = said in _as_text(a.default)
        if not ok:
            wrong.append(f"{cmd} {flag}: help says {said!r}, the default is {a.default!r}")
    assert not wrong and not unknown, wrong + unknown


@pytest.mark.parametrize("cmd, flag, value", [("noise", "--seeds", 8), ("fxlms", "--mesh-hz", 300.0),
                                              ("compare", "--duration-s", 2.0)])
def test_the_walk_reads_the_numbers_it_compares(cmd, flag, value):
    """The walk finds the options and reads their printed default (the check above cannot pass by
    finding nothing)."""
    from avc.cli import build_parser

    found = [(parser, a) for c, parser, a in _walk(build_parser()) if c == cmd and flag in a.option_strings]
    assert len(found) == 1
    parser, a = found[0]
    assert a.default == value and _said_default(_help_text(parser, a)) in _as_text(value)
