import torch

from motif_rl.nn import VectorQuantizer, codebook_perplexity


def _vq(K=4, D=2, **kw):
    vq = VectorQuantizer(K, D, data_init=False, **kw)
    with torch.no_grad():
        vq.codebook.weight.copy_(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]])[:K])
    return vq


def test_nearest_neighbour_codes():
    vq = _vq().eval()
    z = torch.tensor([[[0.1, 0.1], [0.9, 0.2], [0.2, 0.8], [4.0, 4.5]]])
    z_q, z_q_st, codes = vq(z)
    assert codes.tolist() == [[0, 1, 2, 3]]
    assert torch.equal(z_q, vq.codebook.weight[codes])
    assert torch.allclose(z_q_st, z_q)


def test_straight_through_gradient_reaches_the_input():
    vq = _vq().eval()
    z = torch.tensor([[0.1, 0.1], [0.9, 0.2]], requires_grad=True)
    _, z_q_st, _ = vq(z)
    (z_q_st * torch.tensor([[1.0, 2.0], [3.0, 4.0]])).sum().backward()
    assert torch.equal(z.grad, torch.tensor([[1.0, 2.0], [3.0, 4.0]]))  # identity gradient
    assert vq.codebook.weight.grad is None  # the ST path does not train the codebook


def test_codebook_gets_gradient_from_z_q():
    vq = _vq().eval()
    z = torch.tensor([[0.1, 0.1]])
    z_q, _, _ = vq(z)
    (z_q - z).pow(2).sum().backward()
    g = vq.codebook.weight.grad
    assert torch.allclose(g[0], 2 * (torch.tensor([0.0, 0.0]) - z[0]))
    assert torch.equal(g[1:], torch.zeros(3, 2))


def test_data_init_and_dead_code_reinit():
    torch.manual_seed(0)
    vq = VectorQuantizer(8, 2, reinit_every=1, dead_threshold=0.5, usage_decay=0.0).train()
    z = torch.randn(64, 2) + 10.0
    vq(z)  # first training forward: codebook filled with encoder outputs
    assert bool(vq.initialized)
    rows = vq.codebook.weight.detach()
    assert all(((z - r).abs().sum(-1) < 1e-6).any() for r in rows)
    # Make code 0 the only one used: after an update every other code is dead and gets re-seeded.
    with torch.no_grad():
        vq.codebook.weight.copy_(torch.tensor([[0.0, 0.0]] + [[100.0, 100.0]] * 7))
    vq(torch.zeros(16, 2))
    assert int(vq.dead_codes().sum()) == 7
    z2 = torch.randn(32, 2) - 3.0
    vq(z2)
    moved = vq.codebook.weight.detach()[1:]
    assert all(((z2 - r).abs().sum(-1) < 1e-6).any() for r in moved)


def test_eval_does_no_upkeep():
    vq = _vq().eval()
    before = vq.codebook.weight.detach().clone()
    vq(torch.randn(10, 2))
    assert torch.equal(before, vq.codebook.weight)
    assert int(vq.num_updates) == 0


def test_perplexity():
    assert torch.isclose(codebook_perplexity(torch.arange(8), 8), torch.tensor(8.0))
    assert torch.isclose(
        codebook_perplexity(torch.zeros(10, dtype=torch.long), 8), torch.tensor(1.0)
    )
    assert torch.isclose(codebook_perplexity(torch.tensor([0, 0, 1, 1]), 8), torch.tensor(2.0))
