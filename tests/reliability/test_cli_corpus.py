"""Every case of the bad-input corpus: the exit status, one line naming the culprit, the disk state.

Data errors exit 1, usage errors 2 (see ``gearpipe.cli._main``).  The model
for the ``predict`` cases is trained once per session.
"""
import pytest

from .corpus import all_cases, prepare_work, run_case, train_model

CASES = all_cases()


@pytest.fixture(scope="session")
def corpus_root(tmp_path_factory):
    return tmp_path_factory.mktemp("corpus")


@pytest.fixture(scope="session")
def model(corpus_root):
    return train_model(corpus_root)


@pytest.mark.parametrize("case", CASES, ids=[f"{c.group}: {c.name}" for c in CASES])
def test_bad_input_is_a_clear_error(case, corpus_root, model, request):
    work = prepare_work(corpus_root, request.node.name.replace("/", "_")[:80])
    work.store_uri, work.model_uri = model
    outcome, code, text = run_case(case, work)
    assert outcome == "clear", f"{outcome}: {text}"
    assert code == case.code, f"exit {code}, expected {case.code}: {text}"
    assert text.startswith("gearpipe ") and ": error: " in text and "\n" not in text


def test_the_corpus_covers_every_fault_class():
    groups = {c.group for c in CASES}
    assert groups == {"dataset", "table", "predict", "import", "simulate", "tracking"}
    assert len(CASES) >= 80
