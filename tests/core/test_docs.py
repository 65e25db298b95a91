"""The figures in README.md and the data READMEs are the data's (vocaltract.io.docs)."""

import pytest

from vocaltract.io import docs
from vocaltract.errors import ConfigError


def test_every_generated_section_is_up_to_date():
    assert docs.update(check=True) == [], "run `./run exec vocaltract docs`"


def test_a_section_that_differs_from_its_data_is_found(monkeypatch):
    monkeypatch.setitem(docs.SECTIONS, "geometry", lambda: "| mesh | area |\n| 6 x 8 | 1 m^2 |")
    assert docs.update(check=True) == ["data/README.md: geometry"]


def test_a_generator_without_a_section_is_an_error(monkeypatch):
    monkeypatch.setitem(docs.SECTIONS, "nowhere", lambda: "")
    with pytest.raises(ConfigError, match="nowhere"):
        docs.update(check=True)


def test_a_generated_file_that_differs_from_its_data_is_found(monkeypatch):
    """docs/results/report.md is the report of results.json: a different rendering is
    found."""
    name = "docs/results/report.md"
    assert name in docs.FILES
    monkeypatch.setitem(docs.FILES, name, lambda: "# another report\n")
    assert docs.update(check=True) == [name]
