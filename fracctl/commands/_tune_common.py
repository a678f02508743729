"""The loop-gain check of ``fracctl tune --plant``, before the search starts.

Its own module so that :mod:`fracctl.commands.tune_plant` does not import
:mod:`fracctl.commands.tune` (which imports it back).
"""

from __future__ import annotations

from typing import Any


def check_loop_gain(G: Any, form: str, filtered: bool) -> None:
    """Refuse a plant whose every loop C G is outside the stability test, before the search.

    An improper plant, a biproper one (deg N = deg D, a pure gain or delay among them) with an
    unfiltered derivative (C G improper), or a biproper one with a delay (C G biproper with a
    delay: a neutral loop, whose stability is not decided) would only end in "no stable
    candidate ... widen the bounds".

    Raises
    ------
    ConfigError
        Naming the plant, the rule and the way out.
    """
    from ..errors import ConfigError
    from ..lti import FORMS, check_form

    form = check_form(form)
    relative = (G.den.degree - G.num.degree) if not G.num.is_zero else 1.0
    kind = "a pure delay" if G.delay and G.num.degree == G.den.degree == 0 else (
        "a pure gain" if G.num.degree == G.den.degree == 0 else "biproper (deg N = deg D)")
    if relative < -1e-12:
        raise ConfigError(f"--plant {G} is improper (deg N > deg D): no closed loop of it has "
                          "a time response; give a proper plant")
    if relative > 1e-12:
        return
    if G.delay:
        raise ConfigError(
            f"--plant {G} is {kind}: with the delay every loop gain C G keeps kp G(inf) "
            "exp(-L s) at high frequency (a neutral loop, whose stability is not decided here); "
            "give a strictly proper plant (add its actuator or sensor lag)")
    if "kd" in FORMS[form] and not filtered:
        raise ConfigError(
            f"--plant {G} is {kind}: the derivative of the {form} controller makes C G improper "
            "for every candidate; band-limit it (--filter W) or use --controller pi-lambda")
