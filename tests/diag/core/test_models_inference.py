"""propnet's inference path (no autograd) gives the training path's numbers, only faster."""

import torch
import torch.nn.functional as F

from diag.core.models import build_model, max_pool2_ceil, moving_mean


def test_max_pool2_ceil_is_max_pool2d_with_ceil_mode():
    for shape in [(2, 3, 8, 6), (1, 4, 7, 5), (2, 1, 1, 1), (1, 2, 9, 2)]:
        x = torch.randn(shape)
        assert torch.equal(max_pool2_ceil(x), F.max_pool2d(x, 2, ceil_mode=True))


def test_moving_mean_is_avg_pool_without_padding():
    x = torch.randn(2, 1, 40, 5)
    for k in (1, 3, 31, 81):
        want = F.avg_pool2d(x, (k, 1), stride=1, padding=(k // 2, 0), count_include_pad=False)
        got = moving_mean(x, k)
        torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-5)
        # by definition: the mean of the rows that exist within k // 2 of each row
        lo, hi = max(0, 7 - k // 2), min(40, 7 + k // 2 + 1)
        torch.testing.assert_close(got[:, :, 7], x[:, :, lo:hi].mean(dim=2), atol=1e-6, rtol=1e-5)


def test_propnet_inference_matches_training_path():
    torch.manual_seed(0)
    model = build_model("propnet", n_freq=61).eval()
    x = torch.randn(3, 61, 13)
    with torch.enable_grad():
        slow = model(x)
    with torch.no_grad():
        fast = model(x)
    with torch.inference_mode():
        fast2 = model(x)
    torch.testing.assert_close(fast, slow, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(fast2, slow, atol=1e-5, rtol=1e-5)


def test_paper_cnn_inference_is_the_training_path_bit_for_bit():
    torch.manual_seed(0)
    for n_freq, n_frames in [(510, 28), (61, 13)]:  # pooling drops the rows and frames left over
        model = build_model("paper_cnn", n_freq=n_freq, n_frames=n_frames).eval()
        x = torch.randn(4, n_freq, n_frames)
        with torch.enable_grad():
            slow = model(x)
        with torch.inference_mode():
            fast = model(x)
        assert torch.equal(fast, slow)
