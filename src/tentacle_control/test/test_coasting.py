"""Coasting: the heat cut early on a falling reference, its lead shrinking as the wire warms."""

import math

import pytest

from tentacle_control.coasting import FallingReferenceCoast


def test_coasting_cuts_the_heat_only_on_a_falling_slope_and_only_above_the_lead():
    coast = FallingReferenceCoast(lead_s=1.0)
    coast.observe_reference(1.30, 0.0)
    assert not coast.coasting(0.0)  # one reference: no slope yet
    coast.observe_reference(1.299, 0.1)  # falling at 0.01 /s: the lead is 0.01
    assert coast.rate == pytest.approx(-0.01)
    assert coast.coasting(0.005) and coast.coasting(-0.02)  # strain above reference - 0.01
    assert not coast.coasting(0.02)  # strain more than the lead below: the loop heats
    coast.observe_reference(1.30, 0.1)  # rising: never coasts
    assert not coast.coasting(-0.05)
    coast.observe_reference(1.0, 0.1)  # a step down (3 /s) is not a slope
    assert coast.rate == 0.0 and not coast.coasting(-0.3)
    assert not FallingReferenceCoast(lead_s=0.0, rate=-0.01).coasting(-0.1)  # off
    with pytest.raises(ValueError, match="falling_lead_s"):
        FallingReferenceCoast(lead_s=-1.0)
    with pytest.raises(ValueError, match="falling_lead_excess_k"):
        FallingReferenceCoast(lead_s=1.0, excess_k=-4.0)


def test_a_cooling_aware_lead_shrinks_as_the_wire_gets_warmer():
    coast = FallingReferenceCoast(lead_s=1.0, excess_k=4.0, rate=-0.01)  # the full lead: 0.01
    assert coast.lead(3.0) == 1.0 and coast.lead(math.nan) == 1.0  # near ambient, or unknown
    assert coast.lead(8.0) == pytest.approx(0.5) and coast.lead(20.0) == pytest.approx(0.2)
    assert coast.coasting(0.008, excess_c=3.0) and not coast.coasting(0.008, excess_c=8.0)
    assert FallingReferenceCoast(lead_s=1.0, rate=-0.01).coasting(0.008,
                                                                  excess_c=20.0)  # constant lead
