"""FO transfer functions ``N(s)/D(s) exp(-L s)``: algebra, responses, python-control interop.

Modules, each with one job::

    tf.py              FOTransferFunction, the Laplace variable s, exp(-L*s), feedback
    loop.py            FeedbackLoop: a closed loop with a delay (not a ratio of polynomials)
    frequency.py       exact Bode / Nyquist data, margins, control.FrequencyResponseData
    timeresp.py        exact time responses by convolution quadrature of G itself
    cq.py              the quadrature's weights, grids and response samples (timeresp's numerics)
    parse.py           text such as "1/(0.8s^2.2+0.5s^0.9+1) exp(-0.1s)" -> FOTransferFunction
    approximations.py  Oustaloup and Matsuda filters for s^alpha, their error reports
    interop.py         integer-order models for python-control, with their errors

``from fracctl.fotf import s`` then ``G = 1 / (0.8 * s**2.2 + 0.5 * s**0.9 + 1)``;
``step_response(G, 10)`` returns ``control.TimeResponseData``.
"""

from __future__ import annotations

from .frequency import FrequencyResponse, Margins, NyquistData
from .interop import Approximation
from .loop import FeedbackLoop
from .parse import parse_tf
from .tf import FOTransferFunction, as_fotf, exp, feedback, from_control, s
from .timeresp import forced_response, impulse_response, step_response

__all__ = [
    "FOTransferFunction",
    "FrequencyResponse",
    "NyquistData",
    "Margins",
    "Approximation",
    "s",
    "exp",
    "as_fotf",
    "feedback",
    "from_control",
    "FeedbackLoop",
    "parse_tf",
    "step_response",
    "impulse_response",
    "forced_response",
]
