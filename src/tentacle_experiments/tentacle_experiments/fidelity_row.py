"""One row of the plant-fidelity table: a thesis observation, the plant's, and the verdict."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Row:
    observation: str
    thesis: str          # the thesis's value and where it is
    plant: str           # what the plant did
    ok: bool | None      # None: not measured here (said why in ``plant``)

    @property
    def failed(self) -> bool:
        return self.ok is not None and not self.ok
