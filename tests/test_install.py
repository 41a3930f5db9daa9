"""The Blender extra: bpy imports beside numpy 1.x, healpy 1.17 and the training stack."""

import pytest


@pytest.mark.blender
def test_bpy_imports_with_the_pinned_stack():
    try:
        import bpy
    except ImportError as error:  # a clear failure, never a skip: the README's set-up installs bpy
        pytest.fail(
            f"bpy is not importable ({error}); install with pip install -e '.[blender,dev]' on Python 3.11, "
            "or deselect Blender tests with -m 'not blender'"
        )
    import healpy
    import lightning
    import numpy
    import timm
    import torchmetrics
    import webdataset

    assert bpy.app.version[:2] in {(4, 5), (5, 0)}
    assert numpy.__version__.startswith("1.")
    assert healpy.__version__.startswith("1.17")
    for module in (lightning, timm, torchmetrics, webdataset):
        assert module.__version__
