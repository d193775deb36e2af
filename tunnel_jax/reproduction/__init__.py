"""A reproduction report of the paper's findings, claim by claim (docs/reproduction.md).

- `Reading`: how the points the paper leaves open are read; `PAPER` is NOTES.md's
  reading, `READINGS` the alternatives tried;
- `CLAIMS`: every finding of Sects. 5-7 and of the conclusions, each with the test
  that judges it;
- `reproduce`: the claim table under each reading (facts and verdicts),
  `markdown_table` and `verdict_matrix` to print it.
"""

from ._claims import CLAIMS as CLAIMS, Claim as Claim, judge_all as judge_all
from ._reading import PAPER as PAPER, READINGS as READINGS, Reading as Reading
from ._report import (
    claim_table as claim_table,
    markdown_table as markdown_table,
    records_for as records_for,
    reproduce as reproduce,
    verdict_matrix as verdict_matrix,
)
