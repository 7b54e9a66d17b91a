"""Storage capacity at run time: which piece's vessel holds which shelf slot.

The plant file gives the storage station a `capacity` (slots). A piece's vessel takes a slot
when the piece is admitted (its first pick-up: the operator has loaded the empty vessel
there) and keeps it until the piece is finished — last layer stored and hardened — when the
operator takes the piece out. The scheduler bounds the pieces in progress by the capacity
too; this is the executor's own check, so that a plan that does not (or an execution that
runs late) never puts two vessels in one slot: a first pick-up waits for a free slot.

Step-free bookkeeping; the executor asks `admit` before a piece's first pick-up and tells
`layer_stored` when a layer is back in storage.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class StorageSlots:
    capacity: int
    hardening_s: float
    layers: dict[str, int]                          # piece -> number of layers in the recipe
    slot_of: dict[str, int] = field(default_factory=dict)        # admitted piece -> slot
    finished_at: dict[str, float] = field(default_factory=dict)  # piece -> last layer stored

    def __post_init__(self) -> None:
        self.capacity = max(1, int(self.capacity))
        used: dict[int, str] = {}
        for piece, slot in self.slot_of.items():
            if not 1 <= slot <= self.capacity:
                raise ValueError(f"storage: {piece} is in slot {slot}, outside 1..{self.capacity}")
            if slot in used:
                raise ValueError(f"storage: {piece} and {used[slot]} are both in slot {slot}")
            used[slot] = piece

    def occupied(self, now: float) -> dict[int, str]:
        """slot -> piece, for pieces whose vessel is still in the plant at `now`."""
        return {s: p for p, s in self.slot_of.items()
                if p not in self.finished_at or now < self.finished_at[p] + self.hardening_s}

    def admit(self, piece: str, now: float, prefer: int | None = None) -> tuple[int | None, str]:
        """(slot, "") if the piece has (or now gets) a slot — `prefer` (its home slot) when
        that is free, else the lowest free one; (None, why) if every slot holds a vessel."""
        if piece in self.slot_of:
            return self.slot_of[piece], ""
        taken = self.occupied(now)
        free = [s for s in range(1, self.capacity + 1) if s not in taken]
        if not free:
            names = ", ".join(taken[s] for s in sorted(taken))
            return None, f"a free storage slot (all {self.capacity} hold vessels: {names})"
        slot = prefer if prefer in free else free[0]
        # A slot freed by a finished piece is reused; forget that piece's claim on it.
        for p, s in list(self.slot_of.items()):
            if s == slot:
                del self.slot_of[p]
        self.slot_of[piece] = slot
        return slot, ""

    def layer_stored(self, piece: str, layer: int, now: float) -> None:
        if layer + 1 >= self.layers.get(piece, layer + 1):
            self.finished_at[piece] = now
