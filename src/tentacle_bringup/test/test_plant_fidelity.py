"""The plant-fidelity table's short version: the rows the virtual bench meets today must stay met.

The full table (``benchmarks/plant_fidelity.py``) also has the load, tentacle and closed-loop rows;
the rows listed in ``NOT_YET_MET`` wait for the thermal and electrical constants' recalibration,
and this test fails when one of them starts to pass, so that the list is kept true.
"""

from tentacle_bringup.plant_fidelity import fidelity_rows, format_table

NOT_YET_MET = {
    "strain saturated (98 % of the stroke) from",
    "... at a thermocouple reading of",
    "6.1 % duty -> thermocouple",
}


def test_the_quick_fidelity_rows_hold():
    rows = fidelity_rows(quick=True)
    table = format_table(rows)
    assert len(rows) >= 11, table
    failing = {row.observation for row in rows if row.failed}
    assert failing == NOT_YET_MET, table
