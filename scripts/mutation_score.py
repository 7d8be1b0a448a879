"""Print the mutation score of the last ``mutmut run`` and every mutant that was not killed.

``make mutate`` runs mutmut (configured in pyproject.toml's ``[tool.mutmut]``), then this:

    killed 1900 / 2117 mutants (89.7 %); 150 survived, 40 no tests, 27 timeout
    survived: qualify.sinks.junit.x_yield_text__mutmut_12
        --- qualify/sinks/junit.py
        ...

Killed means a test failed with the mutant in place (mutmut's own "killed"); every other
outcome (survived, no test reached it, timeout, not checked) counts against the score.
The mutants judged equivalent are listed with their reasons in docs/verification.md.
"""

from __future__ import annotations

import sys
from collections import Counter

from mutmut.mutation.data import SourceFileMutationData
from mutmut.mutation.diff_apply import get_diff_for_mutant
from mutmut.stats import status_by_exit_code
from mutmut.utils.file_utils import walk_mutatable_files


def main() -> int:
    outcomes: dict[str, tuple[str, object]] = {}
    for path in walk_mutatable_files():
        data = SourceFileMutationData(path=path)
        data.load()
        for name, code in data.exit_code_by_key.items():
            outcomes[name] = (status_by_exit_code[code], path)
    if not outcomes:
        print("no mutation results: run `make mutate` (mutmut run) first")
        return 1
    counts = Counter(status for status, _ in outcomes.values())
    total, killed = len(outcomes), counts.pop("killed", 0)
    others = ", ".join(f"{n} {status}" for status, n in counts.most_common())
    print(
        f"killed {killed} / {total} mutants ({100 * killed / total:.1f} %); {others or 'none left'}"
    )
    for name, (status, path) in sorted(outcomes.items()):
        if status == "killed":
            continue
        print(f"\n{status}: {name}")
        try:
            diff = get_diff_for_mutant(name, path=path)
        except Exception as exc:  # a mutant that cannot be shown is still listed
            diff = f"(no diff: {exc})"
        print("\n".join("    " + line for line in diff.splitlines()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
