"""proto/README.md cites a test for every edge case it states: each cited test exists (a
GoogleTest in tests/firmware, a pytest in tests/), so a renamed or dropped test cannot leave the
document claiming a proof that is gone."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_test_the_protocol_document_cites_exists():
    document = (ROOT / "proto" / "README.md").read_text()
    edges = document[document.index("## Edge cases"):document.index("## Changes to the wire contract")]
    # What follows "*Test:*" or "*Tests:*" up to the end of its paragraph names tests only.
    citations = re.findall(r"\*Tests?:\*(.*?)(?:\n\n|$)", edges, re.DOTALL)
    cited = {name for text in citations for name in re.findall(r"`(\w+)`", text)}
    sources = "\n".join(path.read_text() for path in [*(ROOT / "tests" / "firmware").glob("*.cpp"),
                                                       *(ROOT / "tests").rglob("test_*.py")])
    defined = set(re.findall(r"TEST(?:_F|_P)?\(\s*\w+,\s*(\w+)\)", sources))
    defined |= set(re.findall(r"^def (test_\w+)", sources, re.MULTILINE))
    assert len(cited) > 40
    assert sorted(cited - defined) == []
