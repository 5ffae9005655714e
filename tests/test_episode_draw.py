"""The contact commands' shared parts on their own (``tasks/contact/mdp/episode_draw.py``,
``contact_labels.py``): no env, plain tensors."""

from __future__ import annotations

import pytest
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.tasks.contact.mdp.contact_labels import (
    commanded_labels,
    eval_far_variant,
    override_indices,
)
from contactmimic.tasks.contact.mdp.episode_draw import EpisodeDraw

N = 4000


def _draw(mix_prob: float | None) -> tuple[EpisodeDraw, torch.Tensor, torch.Tensor]:
    draw = EpisodeDraw(N, "cpu", stand_ratio=0.2, p_remove=0.3, p_far=0.5, p_flip=0.4,
                       mix_prob=mix_prob, grouped_share=0.5)
    num_far = torch.tensor([0, 3]).repeat(N // 2)
    mixable = torch.tensor([True, True, False, False]).repeat(N // 4)
    torch.manual_seed(0)
    far, variant = draw.draw(torch.ones(N, dtype=torch.bool), num_far,
                             mixable if mix_prob is not None else None)
    return draw, far, variant


@pytest.mark.parametrize("mix_prob", [None, 0.5])
def test_draw_takes_one_uniform_per_world_and_choice(mix_prob: float | None) -> None:
    """Stand, removed, (mixed,) far, flip, variant: one ``torch.rand(N)`` each, in that
    order, whatever worlds reset (so a resumed run's random stream stays the same)."""
    _draw(mix_prob)
    after = torch.rand(1)
    torch.manual_seed(0)
    for _ in range(5 + (mix_prob is not None)):
        torch.rand(N)
    assert torch.equal(after, torch.rand(1))


@pytest.mark.parametrize("mix_prob", [None, 0.5])
def test_draw_gives_each_world_one_kind(mix_prob: float | None) -> None:
    draw, far, variant = _draw(mix_prob)
    num_far = torch.tensor([0, 3]).repeat(N // 2)
    kinds = draw.kinds(~far)
    assert set(kinds) == set(draw.kind_names)
    assert torch.equal(torch.stack(list(kinds.values())).sum(0), torch.ones(N, dtype=torch.long))
    assert not (far & (num_far == 0)).any()  # far only where the motion has variants
    assert bool(((variant >= 0) & (variant < num_far.clamp(min=1))).all())
    assert not (draw.flip & (draw.stand | draw.removed | draw.mixed)).any()
    if mix_prob is not None:
        mixable = torch.tensor([True, True, False, False]).repeat(N // 4)
        assert draw.mixed.any() and not (draw.mixed & ~mixable).any()
    else:
        assert not draw.mixed.any()


@pytest.mark.parametrize("mix_prob", [None, 0.5])
def test_configured_mix_is_a_distribution(mix_prob: float | None) -> None:
    draw, _, _ = _draw(mix_prob)
    mix = draw.configured_mix()
    assert list(mix) == list(draw.kind_names)
    assert sum(mix.values()) == pytest.approx(1.0)
    assert mix["stand"] == pytest.approx(0.2) and mix["removed"] == pytest.approx(0.8 * 0.3)


def test_stand_episodes_last_the_frames_left() -> None:
    draw = EpisodeDraw(3, "cpu", 1.0, 0.0, 0.0, 0.0)
    draw.stand[:2] = True
    start = draw.start_frames(torch.tensor([10, 40, 5]), 49)
    assert start.tolist() == [0, 0, 5]
    draw.begin_stand(torch.tensor([True, True, True]))
    assert draw.stand_steps_left.tolist() == [39, 9, 0]
    for _ in range(9):
        draw.count_stand_step()
    assert draw.stand_over.tolist() == [False, True, False]


def test_commanded_labels_apply_flip_removal_and_override() -> None:
    labels = torch.tensor([[[1.0, 0.0], [1.0, 1.0]]]).expand(4, 2, 2).clone()
    mask = torch.tensor([[1.0, 0.0], [0.0, 0.0]])  # one task pair: body 0, part 0
    on = torch.tensor([True, False, True, True])
    removed = torch.tensor([0.0, 0.0, 1.0, 0.0])[:, None, None]
    override = torch.tensor([[-1.0, -1.0]] * 3 + [[0.0, -1.0]])
    out = commanded_labels(labels, labels, mask, on, removed, override)
    assert out[0].tolist() == [[1.0, 0.0], [1.0, 1.0]]  # as the clip
    assert out[1].tolist() == [[0.0, 0.0], [1.0, 1.0]]  # task pair off, the others kept
    assert out[2].tolist() == [[0.0, 0.0], [0.0, 0.0]]  # removed: every label 0
    assert out[3].tolist() == [[0.0, 0.0], [1.0, 1.0]]  # body 0 forced off


def test_override_bodies_and_eval_far_variant() -> None:
    assert override_indices(("a", "b", "c"), ["c", "a"]) == [2, 0]
    assert override_indices(("a", "b"), None) == [0, 1]
    with pytest.raises(ContactMimicError, match="unknown contact bodies"):
        override_indices(("a", "b"), ["z"])
    assert eval_far_variant((0.05, 0.075, 0.1)) == 1
    assert eval_far_variant((0.05, 0.1, 0.2)) == 1 and eval_far_variant((0.05,)) == 0
