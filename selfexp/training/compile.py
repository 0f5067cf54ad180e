"""torch.compile of TorchRL's SAC loss (forward and backward) on the backends `sac.compile_backend` names.

`inductor` is PyTorch's inductor with two changes of ours, found by profiling the SAC update on a 2-core
AVX-512 Xeon (benchmarks/train_throughput.py): inductor lowers ReLU's backward, `threshold_backward`, to a
comparison whose boolean mask its partitioner saves from the forward pass, and its vectorised CPU code
stores and reloads such masks about 10x slower than the float maths around them (2 ms per mask of
2 x 1024 x 150 elements here, against 0.15 ms in eager PyTorch). We decompose the backward as
`grad * max(sign(out), 0)` instead, which is exact for a threshold of 0 (ReLU's output is never negative)
and leaves only float tensors to save, and leaky ReLU's backward alike. And random numbers come from
PyTorch's kernels (see `inductor_backend`). With them the compiled update runs below plain PyTorch's time
at every benchmarked shape, where stock inductor ran up to 1.8x slower.
"""

from __future__ import annotations

import functools

import torch

aten = torch.ops.aten


class CompilerMissing(RuntimeError):
    """sac.compile_backend=inductor on a machine without a C++ compiler."""


def threshold_backward_without_masks(grad: torch.Tensor, out: torch.Tensor, threshold) -> torch.Tensor:
    """`aten.threshold_backward` (gradient where `out > threshold`, else 0) without a boolean intermediate
    for threshold 0; other thresholds keep PyTorch's own formula."""
    if isinstance(threshold, (int, float)) and threshold == 0:
        return grad * torch.sign(out).clamp_min(0)
    return torch.where(out <= threshold, torch.zeros_like(grad), grad)


@functools.cache
def _cxx_compiler() -> str | None:
    """The C++ compiler inductor would use (its own search: $CXX, then g++), or None."""
    from torch._inductor.cpp_builder import get_cpp_compiler

    try:
        return get_cpp_compiler()
    except Exception:  # inductor raises InvalidCxxCompiler; a broken toolchain may raise others
        return None


def leaky_relu_backward_without_masks(
    grad: torch.Tensor, x: torch.Tensor, negative_slope, self_is_result: bool
) -> torch.Tensor:
    """`aten.leaky_relu_backward` (gradient where `x > 0`, slope times it elsewhere) without a boolean
    intermediate: `clamp(sign(x), slope, 1)` is exactly 1 or the slope for 0 <= slope <= 1 (the input's sign
    is the output's sign then, so `self_is_result` changes nothing); other slopes keep PyTorch's formula."""
    if isinstance(negative_slope, (int, float)) and 0 <= negative_slope <= 1:
        return grad * torch.sign(x).clamp(negative_slope, 1)
    return torch.where(x > 0, grad, grad * negative_slope)


# our decompositions, in place of inductor's own for these ops while a loss compiles
_OUR_DECOMPOSITIONS = {
    aten.threshold_backward.default: threshold_backward_without_masks,
    aten.leaky_relu_backward.default: leaky_relu_backward_without_masks,
}


def inductor_backend(gm: torch.fx.GraphModule, example_inputs):
    """torch.compile backend: inductor with the mask-free ReLU and leaky-ReLU backwards above.

    Random numbers (the actor's reparameterised noise) come from PyTorch's own kernels (`fallback_random`):
    inductor's generated CPU code calls a scalar Philox normal per element, for all 16 lanes of a vector when
    only 8 action dimensions are live, which took ~1 ms of a 10 ms update at batch 1024. The noise is then
    also the same stream as eager PyTorch's for the same seed.

    Our decompositions go into inductor's own table (the one `fallback_random` selects) for the compile, not
    through compile_fx's `decompositions=`: a table passed there is part of inductor's FX-graph cache key and
    holds a pybind11 function that cannot be pickled, so the cache was bypassed and every process compiled
    afresh. Both caches' keys carry a hash of our decompositions' source (`cache_key_tag`, which AOTAutograd's key
    takes in with inductor's), so an entry of stock inductor is never reused. AOTAutograd's cache takes the loss with
    its autograd.Functions allowed (TorchRL's safe tanh is one; PyTorch keeps that off by default until tested
    more widely): the Function's forward and backward are traced into the graph the key hashes, so a changed
    Function misses. A later process then pays only TorchDynamo's trace (docs/performance_notes.md)."""
    from unittest import mock

    from torch._inductor import decomposition
    from torch._inductor.compile_fx import compile_fx

    with (
        torch._functorch.config.patch(autograd_cache_allow_custom_autograd_functions=True),
        torch._inductor.config.patch(fallback_random=True),
        torch.compiler.config.patch(cache_key_tag=torch.compiler.config.cache_key_tag + _cache_tag()),
        mock.patch.dict(decomposition.decompositions, _OUR_DECOMPOSITIONS),
    ):
        return compile_fx(gm, example_inputs)


@functools.cache
def _cache_tag() -> str:
    """What sets our compiles apart from stock inductor's, for the compile caches' keys: a hash of the source of
    our decompositions and of the backend that applies them."""
    import hashlib
    import inspect

    fns = (threshold_backward_without_masks, leaky_relu_backward_without_masks, inductor_backend)
    source = "".join(inspect.getsource(f) for f in fns)
    return "selfexp-" + hashlib.sha256(source.encode()).hexdigest()[:16]


def resolve_backend(backend: str) -> str:
    """`auto` is inductor where a C++ compiler is installed and aot_eager elsewhere; other names stay.
    Raises CompilerMissing for an explicit inductor without a compiler."""
    if backend == "auto":
        return "inductor" if _cxx_compiler() is not None else "aot_eager"
    if backend == "inductor" and _cxx_compiler() is None:
        raise CompilerMissing(
            "sac.compile_backend=inductor needs a C++ compiler (g++ on PATH, or set CXX); "
            "install one or use sac.compile_backend=aot_eager"
        )
    return backend


def compile_loss(loss: torch.nn.Module, backend: str):
    """The loss module through torch.compile on `backend` (a `sac.compile_backend` value, checked by SACConfig).

    dynamic=False: one batch size per run, so shapes are specialised instead of traced symbolically."""
    backend = resolve_backend(backend)
    return torch.compile(loss, backend=inductor_backend if backend == "inductor" else backend, dynamic=False)
