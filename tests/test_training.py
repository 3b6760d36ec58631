import io

import numpy as np
import pytest
import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.fuzzy.equations import LearningRates, batch_update_
from neurofuzzy.learn.training import (
    TrainConfig,
    Trainer,
    TrainingData,
    evaluate_loss,
    least_squares_consequents,
)
from tests.support import mapping_samples


def data(n=600, seed=1, weights=False):
    x, y = mapping_samples(n, seed)
    w = torch.rand(n, generator=torch.Generator().manual_seed(seed), dtype=torch.float64) if weights else None
    return TrainingData(x, y, w)


@pytest.mark.parametrize("weights", [False, True])
def test_both_gradient_sources_fill_the_same_grads(weights):
    batch = data(weights=weights)
    grads = {}
    for method in ("manual", "autograd"):
        trainer = Trainer(paper_controller(dtype=torch.float64), TrainConfig(method=method))
        loss = trainer.fill_gradients(batch)
        grads[method] = [p.grad.clone() for p in trainer.layer.parameters()], loss
    for gm, ga in zip(grads["manual"][0], grads["autograd"][0], strict=True):
        torch.testing.assert_close(gm, ga, rtol=1e-10, atol=1e-10 * ga.abs().max().item())
    assert grads["manual"][1] == pytest.approx(grads["autograd"][1], rel=1e-12)


@pytest.mark.parametrize("batch_size", [600, 10**6])
def test_manual_method_is_eq_14_to_16(batch_size):
    """One full-batch epoch of the trainer (SGD, one group per Gamma) equals one step of eq. 14-16: a batch of
    every sample or more (the estimator's)."""
    d = data()
    cfg = TrainConfig(method="manual", epochs=1, batch_size=batch_size, gamma_a=0.3, gamma_b=0.1, gamma_c=1.5)
    trainer = Trainer(paper_controller(dtype=torch.float64), cfg)
    trainer.train_epoch(d)
    reference = paper_controller(dtype=torch.float64)
    batch_update_(reference, d.inputs, d.targets, LearningRates(0.3, 0.1, 1.5))
    for p, q in zip(trainer.layer.parameters(), reference.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-12, atol=1e-12)


def test_hybrid_least_squares_matches_numpy():
    d = data(weights=True)
    layer = paper_controller(dtype=torch.float64)
    c, _ = least_squares_consequents(layer, d.inputs, d.targets, d.weights, ridge=0.0)
    phi = layer.firing_strengths(d.inputs).detach().numpy()
    sw = np.sqrt(d.weights.numpy())[:, None]
    expected, *_ = np.linalg.lstsq(phi * sw, d.targets.numpy() * sw, rcond=None)
    np.testing.assert_allclose(c.numpy(), expected, rtol=1e-6, atol=1e-6)


def test_hybrid_keeps_the_singletons_of_rules_no_sample_fires():
    layer = paper_controller(dtype=torch.float64)
    far_corner = TrainingData(torch.tensor([[-90.0, 0.0]] * 50, dtype=torch.float64),
                              torch.full((50, 1), 20.0, dtype=torch.float64))  # fmt: skip
    c, _ = least_squares_consequents(layer, far_corner.inputs, far_corner.targets, None, TrainConfig.ridge)
    assert torch.isfinite(c).all()
    # rule r21 (LR, L) is far from (-90, 0): its singleton stays where it was.
    assert c[20].item() == pytest.approx(layer.singletons[20].item(), abs=1e-6)


@pytest.mark.parametrize("method", ["manual", "autograd", "hybrid"])
def test_each_method_fits_and_keeps_the_best_validation_epoch(method):
    train, val = data(800, 1), data(400, 2)
    cfg = TrainConfig(method=method, epochs=12, batch_size=64, lr=1.0, gamma_a=0.5, gamma_b=0.2, gamma_c=2.0)
    trainer = Trainer(paper_controller(dtype=torch.float64), cfg)
    before = evaluate_loss(trainer.layer, val)[1]
    state = trainer.fit(train, val)
    after = evaluate_loss(trainer.layer, val)
    assert after[1] < 0.25 * before
    best = min(h["loss/val"] for h in state.history)
    assert after[0] == pytest.approx(best, rel=1e-12)
    assert state.best_epoch == min(state.history, key=lambda h: h["loss/val"])["epoch"]
    assert (trainer.layer.widths >= trainer.layer.width_floor).all()


def test_early_stopping_after_patience():
    train = data(400, 1)
    val = TrainingData(train.inputs, -train.targets)  # learning the training data makes validation worse
    trainer = Trainer(paper_controller(dtype=torch.float64),
                      TrainConfig(method="autograd", epochs=50, patience=3, lr=2.0))  # fmt: skip
    state = trainer.fit(train, val)
    assert state.stopped_early
    assert state.epoch == state.best_epoch + 3


def test_patience_0_never_stops_early():
    train = data(400, 1)
    val = TrainingData(train.inputs, -train.targets)
    trainer = Trainer(paper_controller(dtype=torch.float64),
                      TrainConfig(method="autograd", epochs=8, patience=0, lr=2.0))  # fmt: skip
    state = trainer.fit(train, val)
    assert state.epoch == 8 and not state.stopped_early


@pytest.mark.parametrize(
    "losses, scale",
    [
        ([5, 4, 3, 2, 1], 1.1),  # four decreases in a row
        ([5, 6, 4, 6, 4], 0.9),  # two up-down oscillations
        ([5, 4, 4.5, 3, 2], 1.0),  # neither
        ([5, 4, 3, 2, 1, 0.9, 0.8, 0.7, 0.6], 1.1 * 1.1),  # the count restarts after each change
    ],
)
def test_jang_step_size_rule(losses, scale):
    trainer = Trainer(paper_controller(), TrainConfig(method="manual", step_adaptation=True, gamma_a=0.2))
    for loss in losses:
        trainer.adapt_step_size(loss)
    assert trainer.state.step_scale == pytest.approx(scale)
    assert trainer.optimizer.param_groups[0]["lr"] == pytest.approx(0.2 * scale)


def test_checkpoint_loads_with_weights_only_and_resumes_the_same():
    train, val = data(300, 1), data(200, 2)
    cfg = TrainConfig(method="autograd", epochs=6, batch_size=50)
    whole = Trainer(paper_controller(dtype=torch.float64), cfg)
    whole.fit(train, val)

    buffer = io.BytesIO()

    class InterruptAfterEpoch3:
        def on_epoch_end(self, epoch, layer, scalars):
            if first.state.epoch == 3:
                torch.save(first.state_dict(), buffer)
                raise KeyboardInterrupt

    first = Trainer(paper_controller(dtype=torch.float64), cfg, [InterruptAfterEpoch3()])
    with pytest.raises(KeyboardInterrupt):
        first.fit(train, val)
    buffer.seek(0)
    second = Trainer(paper_controller(dtype=torch.float64), cfg)
    second.load_state_dict(torch.load(buffer, weights_only=True))
    second.fit(train, val)
    for p, q in zip(whole.layer.parameters(), second.layer.parameters(), strict=True):
        assert torch.equal(p, q)


def test_rejects_unknown_method_and_optimiser():
    with pytest.raises(ValueError, match="method"):
        TrainConfig(method="newton")
    with pytest.raises(ValueError, match="optimiser"):
        Trainer(paper_controller(), TrainConfig(optimizer="Nope"))


def test_evaluate_loss_over_several_pieces_and_chunks_is_the_whole_data_formula(monkeypatch):
    """The forward in FORWARD_CHUNK pieces inside each summed chunk: V and the RMSE are still those of all the
    samples at once, computed here with numpy."""
    from neurofuzzy.learn import training

    monkeypatch.setattr(training, "FORWARD_CHUNK", 64)
    layer = paper_controller(dtype=torch.float64)
    d = data(n=1000, seed=5, weights=True)
    loss, rmse = evaluate_loss(layer, d, chunk=300)  # chunks of 300 rows, each in pieces of 64 and a rest
    with torch.no_grad():
        y = layer(d.inputs).numpy()
    err = y - d.targets.numpy()
    w = d.weights.numpy()
    assert loss == pytest.approx(float(np.mean(w * 0.5 * (err**2).sum(1))), rel=1e-12)
    assert rmse == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-12)


def test_an_epoch_steps_on_every_sample_once():
    """The shuffled epoch (one gather, then slices): batches of 128 over 1000 samples see each sample once."""
    seen = []

    class Recording(Trainer):
        def _write_gradients(self, batch):
            seen.append(batch.inputs[:, 0].clone())
            return super()._write_gradients(batch)

    d = data(n=1000, seed=6)
    trainer = Recording(paper_controller(dtype=torch.float64), TrainConfig(batch_size=128))
    trainer.train_epoch(d)
    assert [len(s) for s in seen] == [128] * 7 + [104]
    assert torch.equal(torch.cat(seen).sort().values, d.inputs[:, 0].sort().values)
