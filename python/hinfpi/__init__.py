"""hinfpi: robust PI controllers for plants with dead time.

D-decomposition of the (kp, ki) plane for a required decay (settling time),
the H-infinity criterion J = sup |S(jw)| over it, a catalogue of candidates
with their measured responses, and the optimum over the whole region; the
dead time is treated exactly throughout, on a Rust core.
"""

from __future__ import annotations

from . import errors, examples
from ._native import __version__ as __version__  # written once, in Cargo.toml
from .batch import design_many
from .catalogue import Candidate, Catalogue, catalogue, settling_sigma
from .controller import PI
from .criterion import FamilyPeak, frequency_grid, sensitivity_peak
from .delays import DelayModel, Kautz, Laguerre, Pade, PadeCascade
from .explorer import Explorer, explore
from .family import Family
from .formatting import format_plant
from .identify import Fit, identify
from .margins import Margins, WorstMargins, margins
from .optimize import MaxKi, Optimum, iso_j, max_ki, optimize
from .plant import Plant
from .plots import (
    plot_bode,
    plot_criterion,
    plot_disturbance,
    plot_fit,
    plot_reference,
    plot_region,
    plot_sweep,
    plot_tradeoff,
)
from .region import Curve, Region, contains, region
from .responses import StepResponse, step_response
from .roots import MaxDecay, abscissa, max_decay
from .sweep import FamilySweep, Sweep, SweepBest, sweep
from .timesweep import TimeSweep, time_sweep
from .tradeoff import Tradeoff
from .verify import DelayInterval, Verification, verify

__all__ = [
    "Plant",
    "Family",
    "FamilyPeak",
    "FamilySweep",
    "WorstMargins",
    "verify",
    "Verification",
    "DelayInterval",
    "DelayModel",
    "Pade",
    "PadeCascade",
    "Laguerre",
    "Kautz",
    "Region",
    "Curve",
    "region",
    "contains",
    "abscissa",
    "max_decay",
    "sensitivity_peak",
    "frequency_grid",
    "sweep",
    "Sweep",
    "SweepBest",
    "time_sweep",
    "TimeSweep",
    "Tradeoff",
    "plot_sweep",
    "plot_region",
    "plot_reference",
    "plot_disturbance",
    "plot_criterion",
    "plot_bode",
    "plot_tradeoff",
    "plot_fit",
    "identify",
    "Fit",
    "step_response",
    "StepResponse",
    "margins",
    "catalogue",
    "design_many",
    "explore",
    "Explorer",
    "optimize",
    "Optimum",
    "max_ki",
    "iso_j",
    "MaxKi",
    "Catalogue",
    "Candidate",
    "settling_sigma",
    "Margins",
    "MaxDecay",
    "PI",
    "format_plant",
    "errors",
    "examples",
]
