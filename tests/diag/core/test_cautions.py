"""Fine-tuning says so when its classes are far apart in size or nothing was held out."""

import pytest

from diag.core.cautions import training_cautions
from diag.core.data import load_dataset


@pytest.mark.slow
def test_unbalanced_classes_and_no_validation_are_named(quad_a):
    data = load_dataset(quad_a)  # 12 healthy, 24 faulty
    healthy = [c for c in data.clips if c.label == "healthy"]
    faulty = [c for c in data.clips if c.label == "faulty"]
    lopsided = data.subset(healthy + faulty[:3])
    lines = training_cautions(lopsided, data.subset(faulty[3:5]), ["healthy", "faulty"])
    assert lines == [lines[0]] and "12 healthy against 3 faulty" in lines[0]
    no_val = training_cautions(data.subset(healthy + faulty[:12]), data.subset([]),
                               ["healthy", "faulty"])
    assert len(no_val) == 1 and "nothing held out for validation" in no_val[0]
    assert training_cautions(data.subset(healthy + faulty[:12]), data.subset(faulty[12:14]),
                             ["healthy", "faulty"]) == []
