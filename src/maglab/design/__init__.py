"""Controller design: Mudry's PD, filtered PD, PID, lead/lag, Method B (stable and generalized), prefilters,
feedforward, and the automatic mode from specifications on the sampled loop (:func:`auto_design`). Every designer
returns a :class:`Design` (controller as a Zpk, ``.tf``, plant, spec, parameters, loop analysis).

Convention: unity negative feedback on ``J = C P``; the maglev plant's gain is negative, so stabilizing
controllers carry the minus sign (see docs/design.md).
"""

# ruff: noqa: F401  (the TYPE_CHECKING imports are the exports, for type checkers)
from typing import TYPE_CHECKING

from maglab.lazy_exports import lazy_namespace

# submodule -> the names it exports; each is imported when first used (maglab.lazy_exports)
_SOURCES = {
    "auto": ("AutoDesign", "auto_design"),
    "base": ("Design", "make_design"),
    "bmethod": ("bmethod", "bmethod_shape", "ks_from_loop_dc_gain"),
    "bmethod_stable": ("BensoussanBounds", "bensoussan_bounds", "bmethod_stable", "check_sensitivity_spec"),
    "feedback_linearization": ("FeedbackLinearizingController", "InputOutputLinearization", "chain_design"),
    "factor": ("GainRange", "PlantFactors", "factor_plant", "stabilizing_gain_range"),
    "feedforward": ("Feedforward", "feedforward_f2", "pulse_train"),
    "freqpulse": ("pulse_responses_figure", "pulse_step_response", "sloped_pulse_step_response"),
    "leadlag": ("LeadLag", "lead_at_crossover", "lead_design", "lead_lag", "lead_lag_controller",
                "lead_lag_from_section"),
    "pd": ("MudryPDGains", "mudry_pd", "mudry_pd_gains", "pd", "pd_filtered"),
    "pid": ("PID_PARAMETER_NAMES", "pid", "pid_controller", "pid_pole_placement"),
    "prefilter": ("StepSignal", "deductive_prefilter", "geometric_staircase", "lag_prefilter", "lowpass_prefilter",
                  "staircase"),
    "schedule": ("ScheduledStateFeedback", "gap_design"),
    "specs": ("Specs",),
    "thesis": ("thesis_bmethod", "thesis_controller", "thesis_controller_design", "thesis_controller_zpk",
               "thesis_plant", "thesis_table41_design"),
}
__getattr__, __dir__, __all__ = lazy_namespace(__name__, _SOURCES)

if TYPE_CHECKING:
    from maglab.design.auto import AutoDesign, auto_design
    from maglab.design.base import Design, make_design
    from maglab.design.bmethod import bmethod, bmethod_shape, ks_from_loop_dc_gain
    from maglab.design.bmethod_stable import (
        BensoussanBounds,
        bensoussan_bounds,
        bmethod_stable,
        check_sensitivity_spec,
    )
    from maglab.design.factor import (
        GainRange,
        PlantFactors,
        factor_plant,
        stabilizing_gain_range,
    )
    from maglab.design.feedback_linearization import (
        FeedbackLinearizingController,
        InputOutputLinearization,
        chain_design,
    )
    from maglab.design.feedforward import Feedforward, feedforward_f2, pulse_train
    from maglab.design.freqpulse import (
        pulse_responses_figure,
        pulse_step_response,
        sloped_pulse_step_response,
    )
    from maglab.design.leadlag import (
        LeadLag,
        lead_at_crossover,
        lead_design,
        lead_lag,
        lead_lag_controller,
        lead_lag_from_section,
    )
    from maglab.design.pd import MudryPDGains, mudry_pd, mudry_pd_gains, pd, pd_filtered
    from maglab.design.pid import (
        PID_PARAMETER_NAMES,
        pid,
        pid_controller,
        pid_pole_placement,
    )
    from maglab.design.prefilter import (
        StepSignal,
        deductive_prefilter,
        geometric_staircase,
        lag_prefilter,
        lowpass_prefilter,
        staircase,
    )
    from maglab.design.schedule import ScheduledStateFeedback, gap_design
    from maglab.design.specs import Specs
    from maglab.design.thesis import (
        thesis_bmethod,
        thesis_controller,
        thesis_controller_design,
        thesis_controller_zpk,
        thesis_plant,
        thesis_table41_design,
    )
