"""The per-episode augmentation draw of the contact commands (paper section 3.2, and the
stand episodes of the authors' release) and the per-world kind of episode it leaves.

At reset each world draws, in this order (one ``torch.rand(N)`` each, every world, so the
random stream does not depend on which worlds reset): ``stand`` with ``stand_ratio``;
``removed`` with ``p_remove`` unless standing; for a motion set that mixes labels, ``mixed``
with ``mix_prob`` where its motion has a partner; ``far`` with ``p_far`` where the motion
has far variants; ``flip`` with ``p_flip``; and the far variant, uniform over the motion's.
An episode takes at most one of stand, removed and mixed; far and flip only without them.

A stand episode holds frame 0 for as long as the motion episode it replaces would last:
the control steps from the drawn start frame to the clip's last frame.
"""

from __future__ import annotations

import torch

VARIANTS = ("near_on", "near_off", "far_off", "far_on", "removed", "stand")
"""The kinds of episode a reset draws: near or far keypoints with the task label on or off,
the object removed, or standing still at frame 0 (the stand-still curriculum)."""
MIXED = "mixed"
"""The kind of a motion set's episode given its partner motion's labels."""


class EpisodeDraw:
    """The probabilities of the kinds of episode and each world's current kind."""

    def __init__(self, num_envs: int, device: torch.device | str, stand_ratio: float,
                 p_remove: float, p_far: float, p_flip: float, mix_prob: float | None = None,
                 grouped_share: float = 0.0) -> None:
        """``mix_prob`` None: no label mixing (nothing drawn for it); ``grouped_share``:
        the share of the motions that have a partner to mix labels with."""
        self.num_envs, self.device = num_envs, device
        self.stand_ratio, self.p_remove, self.p_far, self.p_flip = (
            stand_ratio, p_remove, p_far, p_flip)
        self.mix_prob, self.grouped_share = mix_prob, grouped_share
        n = num_envs
        self.stand = torch.zeros(n, dtype=torch.bool, device=device)
        """Per world: a stand episode (reference held at frame 0, object in place)."""
        self.removed = torch.zeros(n, dtype=torch.bool, device=device)
        """Per world: the objects parked out of reach, every label 0."""
        self.flip = torch.zeros(n, dtype=torch.bool, device=device)
        """Per world: the task labels flipped (near: off, far: on)."""
        self.mixed = torch.zeros(n, dtype=torch.bool, device=device)
        """Per world: the labels of its motion's partner (always false without mixing)."""
        self.stand_steps_left = torch.zeros(n, dtype=torch.long, device=device)
        """Per world: control steps left in its stand episode; a stand episode ends at 0."""
        self._steps_to_end = torch.zeros(n, dtype=torch.long, device=device)
        """The last reset draw's clip frames left from each world's drawn start frame."""
        self._bit_weights = torch.tensor([16, 8, 4, 2, 1], device=device)
        """The weights of (removed, stand, mixed, far, flip) in ``kind_code``."""

    @property
    def mixes(self) -> bool:
        return self.mix_prob is not None

    @property
    def kind_names(self) -> tuple[str, ...]:
        """The kinds of episode, in ``kinds`` order."""
        return (*VARIANTS, MIXED) if self.mixes else VARIANTS

    def draw(self, env_mask: torch.Tensor, num_far: torch.Tensor,
             mixable: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Draw the kind of episode of the worlds in ``env_mask``: ``num_far`` (N,) the far
        variants of each world's motion, ``mixable`` (N,) whether it has a partner. Returns
        (far, variant): (N,) bool far keypoints, (N,) long which far variant (0-based)."""
        n, dev = self.num_envs, self.device
        stand = torch.rand(n, device=dev) < self.stand_ratio
        removed = (torch.rand(n, device=dev) < self.p_remove) & ~stand
        kept = ~removed & ~stand
        if self.mix_prob is not None:
            assert mixable is not None
            mixed = (torch.rand(n, device=dev) < self.mix_prob) & mixable & kept
            kept = kept & ~mixed
            torch.where(env_mask, mixed, self.mixed, out=self.mixed)
        far = (torch.rand(n, device=dev) < self.p_far) & (num_far > 0) & kept
        flip = (torch.rand(n, device=dev) < self.p_flip) & kept
        variant = (torch.rand(n, device=dev) * num_far).long().clamp(
            max=(num_far - 1).clamp(min=0))
        for dst, src in ((self.stand, stand), (self.removed, removed), (self.flip, flip)):
            torch.where(env_mask, src, dst, out=dst)
        return far, variant

    def kinds(self, near: torch.Tensor) -> dict[str, torch.Tensor]:
        """(N,) bool per kind of episode (``kind_names``), each world in exactly one;
        ``near`` (N,) whether it follows near keypoints."""
        kept = ~self.removed & ~self.stand
        if self.mixes:
            kept = kept & ~self.mixed
        kinds = {"near_on": kept & near & ~self.flip, "near_off": kept & near & self.flip,
                 "far_off": kept & ~near & ~self.flip, "far_on": kept & ~near & self.flip,
                 "removed": self.removed, "stand": self.stand}
        if self.mixes:
            kinds[MIXED] = self.mixed
        return kinds

    def kind_code(self, far: torch.Tensor) -> torch.Tensor:
        """(N,) long: each world's (removed, stand, mixed, far, flip) packed in 5 bits, the
        row of ``kind_table`` that holds its kind; ``far`` (N,) bool far keypoints."""
        bits = torch.stack((self.removed, self.stand, self.mixed, far, self.flip), dim=-1)
        return (bits * self._bit_weights).sum(-1)

    def kind_table(self, names: tuple[str, ...]) -> torch.Tensor:
        """(32, len(names)) float: row ``kind_code`` holds the 0/1 of each kind in
        ``names`` that ``kinds`` gives a world of those bits."""
        rows = []
        for code in range(32):
            removed, stand, mixed, far, flip = (torch.tensor([bool(code >> s & 1)])
                                                for s in (4, 3, 2, 1, 0))
            draw = EpisodeDraw(1, "cpu", 0.0, 0.0, 0.0, 0.0,
                               self.mix_prob if self.mixes else None)
            draw.removed, draw.stand, draw.mixed, draw.flip = removed, stand, mixed, flip
            kinds = draw.kinds(~far)
            rows.append([float(kinds[k]) for k in names])
        return torch.tensor(rows, device=self.device)

    def configured_mix(self) -> dict[str, float]:
        """The share of each kind of episode the probabilities give: stand stand_ratio; of
        the rest, removed p_remove; of what is left, far p_far and flip p_flip
        independently; mixed, of the grouped motions' kept episodes, mix_prob."""
        moving = 1.0 - self.stand_ratio
        kept, far, flip = moving * (1.0 - self.p_remove), self.p_far, self.p_flip
        mix = {"near_on": kept * (1 - far) * (1 - flip), "near_off": kept * (1 - far) * flip,
               "far_off": kept * far * (1 - flip), "far_on": kept * far * flip,
               "removed": moving * self.p_remove, "stand": self.stand_ratio}
        if self.mix_prob is None:
            return mix
        share = (self.mix_prob * self.grouped_share * (1.0 - self.stand_ratio)
                 * (1.0 - self.p_remove))
        rest = 1.0 - share / max(mix["near_on"] + mix["near_off"] + mix["far_off"]
                                 + mix["far_on"], 1e-9)
        for k in ("near_on", "near_off", "far_off", "far_on"):
            mix[k] *= rest
        mix[MIXED] = share
        return mix

    def set_kind(self, env_mask: torch.Tensor, flip: bool, removed: bool) -> None:
        """The worlds in ``env_mask`` on one trajectory set (evaluation): no stand, no
        mixed labels."""
        self.flip.masked_fill_(env_mask, flip)
        self.removed.masked_fill_(env_mask, removed)
        self.stand.masked_fill_(env_mask, False)
        self.mixed.masked_fill_(env_mask, False)

    # ------------------------------------------------------------------ stand episodes
    def start_frames(self, frames: torch.Tensor, last: torch.Tensor | int) -> torch.Tensor:
        """Stand episodes start at frame 0; the frames left from the drawn ``frames`` to
        ``last`` are kept for their length (``begin_stand``)."""
        self._steps_to_end.copy_(last - frames)
        return torch.where(self.stand, 0, frames)

    def begin_stand(self, env_mask: torch.Tensor) -> None:
        """The stand episodes among ``env_mask`` last the frames kept by ``start_frames``."""
        torch.where(env_mask & self.stand, self._steps_to_end, self.stand_steps_left,
                    out=self.stand_steps_left)

    def count_stand_step(self) -> None:
        """One control step of every stand episode gone."""
        self.stand_steps_left.sub_(self.stand.long()).clamp_(min=0)

    @property
    def stand_over(self) -> torch.Tensor:
        """(N,) bool: a stand episode that has lasted its drawn length."""
        return self.stand & (self.stand_steps_left <= 0)
