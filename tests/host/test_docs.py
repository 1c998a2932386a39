"""The documentation stays in sync with the code: docs/config.md is what `flexarm config-doc`
writes."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def test_config_page_is_what_config_doc_writes(tmp_path):
    out = tmp_path / "config.md"
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "config-doc", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert out.read_text() == (DOCS / "config.md").read_text(), "docs/config.md is stale: run `make docs`"
    stdout = subprocess.run([sys.executable, "-m", "flexarm.cli", "config-doc"],
                            capture_output=True, text=True, cwd=ROOT).stdout
    assert stdout == out.read_text()


def test_config_page_documents_every_field_of_every_kind():
    from flexarm import config
    page = (DOCS / "config.md").read_text()
    for schema in config.SCHEMAS.values():
        assert f'kind = "{schema.kind}"' in page
        for section in schema.sections:
            for field in section.fields:
                assert f"| `{field.name}` |" in page, (schema.kind, section.name, field.name)
