"""The training's linear layers on oneDNN (agents.linear_backend): the same products and
gradients as torch's own, the same parameters, the same saved policy, repeatable bits."""

import pickle

import pytest

torch = pytest.importorskip("torch", reason="needs the train extra (torch)")

from torch import nn  # noqa: E402

from agents.linear_backend import (  # noqa: E402
    BACKENDS,
    onednn_available,
    resolve,
    use_linear_backend,
)
from agents.onednn_linear import MIN_ROWS  # noqa: E402

needs_onednn = pytest.mark.skipif(not onednn_available(), reason=(
    "this torch has no oneDNN linear product on this CPU: 'auto' then keeps torch's own "
    "(tested below without it)"))


def _net(seed: int = 0, bias: bool = True) -> nn.Sequential:
    torch.manual_seed(seed)
    return nn.Sequential(nn.Linear(37, 256, bias=bias), nn.ReLU(), nn.Linear(256, 256),
                         nn.ReLU(), nn.Linear(256, 6, bias=bias))


def _grads(net: nn.Module, x: torch.Tensor, weights: torch.Tensor) -> list:
    net.zero_grad()
    if x.grad is not None:
        x.grad = None
    (net(x) * weights).sum().backward()
    grads = [p.grad.clone() for p in net.parameters()]
    return grads + ([x.grad.clone()] if x.requires_grad else [])


@needs_onednn
@pytest.mark.parametrize("rows", [MIN_ROWS, 1024])
@pytest.mark.parametrize("bias", [True, False])
@pytest.mark.parametrize("input_grad", [True, False])
def test_products_and_gradients_are_torchs_to_float32_rounding(rows, bias, input_grad):
    plain, onednn = _net(bias=bias), _net(bias=bias)
    assert use_linear_backend(onednn, "onednn") == "onednn"
    generator = torch.Generator().manual_seed(rows)
    x = torch.randn(rows, 37, generator=generator).requires_grad_(input_grad)
    weights = torch.randn(rows, 6, generator=generator)
    torch.testing.assert_close(onednn(x), plain(x), rtol=1e-5, atol=1e-5)
    got, want = _grads(onednn, x, weights), _grads(plain, x, weights)
    assert len(got) == len(want) == len(list(plain.parameters())) + input_grad
    for a, b in zip(got, want, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4 * float(b.abs().max()))


@needs_onednn
def test_a_transposed_or_sliced_input_is_read_as_it_is():
    net = _net()
    use_linear_backend(net, "onednn")
    base = torch.randn(37, 2 * MIN_ROWS)
    plain = _net()
    for x in (base.t(), base.t()[::2], torch.randn(MIN_ROWS, 74)[:, ::2].contiguous()[:, :37]):
        torch.testing.assert_close(net(x), plain(x), rtol=1e-5, atol=1e-5)


@needs_onednn
def test_few_rows_and_other_dtypes_take_torchs_own_product_bit_for_bit():
    net, plain = _net(), _net()
    use_linear_backend(net, "onednn")
    x = torch.randn(MIN_ROWS - 1, 37)
    assert torch.equal(net(x), plain(x))
    assert torch.equal(net(x[0]), plain(x[0]))  # a 1-D input
    net64, plain64 = _net().double(), _net().double()
    use_linear_backend(net64, "onednn")
    x64 = torch.randn(2 * MIN_ROWS, 37, dtype=torch.float64)
    assert torch.equal(net64(x64), plain64(x64))


@needs_onednn
def test_the_bits_repeat_run_after_run():
    net = _net()
    use_linear_backend(net, "onednn")
    x = torch.randn(1024, 37, requires_grad=True)
    weights = torch.randn(1024, 6)
    first, second = _grads(net, x, weights), _grads(net, x, weights)
    assert all(torch.equal(a, b) for a, b in zip(first, second, strict=True))


@needs_onednn
def test_the_layers_keep_their_parameters_and_state_and_go_back():
    net = _net()
    parameters = list(net.parameters())
    keys = list(net.state_dict())
    use_linear_backend(net, "onednn")
    assert [type(layer).__name__ for layer in net] == ["OneDnnLinear", "ReLU"] * 2 + [
        "OneDnnLinear"]
    assert all(a is b for a, b in zip(net.parameters(), parameters, strict=True))
    assert list(net.state_dict()) == keys
    copy = pickle.loads(pickle.dumps(net))  # a subclass of nn.Linear, importable
    x = torch.randn(2 * MIN_ROWS, 37)
    assert torch.equal(copy(x), net(x))
    plain = _net(seed=1)
    plain.load_state_dict(net.state_dict())  # a saved policy loads as plain torch
    torch.testing.assert_close(plain(x), net(x), rtol=1e-5, atol=1e-5)
    assert use_linear_backend(net, "torch") == "torch"
    assert all(type(layer) is nn.Linear for layer in net[::2])
    assert all(a is b for a, b in zip(net.parameters(), parameters, strict=True))


def test_auto_means_onednn_where_it_is_and_torch_where_not(monkeypatch):
    import agents.linear_backend as backend

    assert BACKENDS == ("auto", "onednn", "torch")
    assert resolve("auto") == ("onednn" if onednn_available() else "torch")
    monkeypatch.setattr(backend, "onednn_available", lambda: False)
    assert resolve("auto") == "torch"
    net = _net()
    assert use_linear_backend(net, "auto") == "torch"
    assert all(type(layer) is nn.Linear for layer in net[::2])
    with pytest.raises(ValueError, match="no oneDNN linear product"):
        use_linear_backend(net, "onednn")
    with pytest.raises(ValueError, match="must be one of auto, onednn, torch .got 'mkl'"):
        resolve("mkl")


def test_the_training_config_checks_it_at_construction(monkeypatch):
    pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
    import agents.linear_backend as backend
    from agents.training import TrainConfig
    from controllers.param_checks import ParameterError

    assert TrainConfig().linear_backend == "auto"
    with pytest.raises(ParameterError, match=r"TrainConfig\.linear_backend must be one of"):
        TrainConfig(linear_backend="mkl")
    monkeypatch.setattr(backend, "onednn_available", lambda: False)
    with pytest.raises(ParameterError, match=r"TrainConfig\.linear_backend is 'onednn', but"):
        TrainConfig(linear_backend="onednn")
    TrainConfig(linear_backend="auto")  # falls back to torch's own


@needs_onednn
@pytest.mark.parametrize("backend", ["auto", "torch"])
def test_a_training_model_runs_its_policy_on_the_configs_backend(backend):
    pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
    import gymnasium

    from agents.training import TrainConfig, build_model

    env = gymnasium.make("Pendulum-v1")
    config = TrainConfig(linear_backend=backend, net_arch=[32, 32], batch_size=512)
    model = build_model(config, env, None)
    kinds = {type(layer).__name__ for layer in model.policy.modules()
             if isinstance(layer, nn.Linear)}
    assert kinds == ({"OneDnnLinear"} if backend == "auto" else {"Linear"})
    env.close()


@needs_onednn
def test_ppo_on_onednn_repeats_itself_and_learns_what_torchs_does():
    sb3 = pytest.importorskip("stable_baselines3", reason="needs the train extra")
    import gymnasium

    def trained(backend: str) -> list:
        env = gymnasium.make("Pendulum-v1")
        model = sb3.PPO("MlpPolicy", env, n_steps=256, batch_size=128, n_epochs=2, seed=3,
                        device="cpu", policy_kwargs={"net_arch": [64, 64]})
        use_linear_backend(model.policy, backend)
        model.learn(512)
        env.close()
        return [p.detach().clone() for p in model.policy.parameters()]

    first, second, plain = trained("onednn"), trained("onednn"), trained("torch")
    assert all(torch.equal(a, b) for a, b in zip(first, second, strict=True))
    for a, b in zip(first, plain, strict=True):  # the same steps, to float32 rounding
        torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-4)
