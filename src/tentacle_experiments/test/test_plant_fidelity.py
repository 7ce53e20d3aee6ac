"""
The plant-fidelity table's short version: every bench row the virtual plant meets must stay met.

The full table (``benchmarks/plant_fidelity.py``) also has the load, tentacle and closed-loop rows;
this runs the open-loop bench rows with shorter holds, so that a change to the physics that moves
the plant away from one of the thesis's observations fails CI.
"""

from tentacle_experiments import fidelity_rows, format_table


def test_the_quick_fidelity_rows_hold():
    rows = fidelity_rows(quick=True)
    table = format_table(rows)
    assert len(rows) >= 11, table
    assert not [row.observation for row in rows if row.failed], table
