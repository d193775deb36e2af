"""A reproduction report of the paper's findings, claim by claim (docs/reproduction.md).

- `Reading`: how the points the paper leaves open are read; `PAPER` is NOTES.md's
  reading, `READINGS` the alternatives tried; `with_k_h_of_M_h` applies the
  reading of Eq. 19 with the HMD mass alone to a design (the option of the
  reading that explains the most frequency-response findings);
- `CLAIMS`: the checkable statements of Sects. 2.3 and 5-7 and of the
  conclusions, each with the test that judges it and its kind (`KINDS`: a
  finding, a sanity check of the equations, or context); `tally` counts them;
- `reproduce`: the claim table under each reading (facts and verdicts),
  `markdown_table` and `verdict_matrix` to print it.
"""

from ._claims import (
    CLAIMS as CLAIMS,
    KINDS as KINDS,
    Claim as Claim,
    judge_all as judge_all,
    tally as tally,
)
from ._reading import (
    PAPER as PAPER,
    READINGS as READINGS,
    Reading as Reading,
    with_k_h_of_M_h as with_k_h_of_M_h,
)
from ._report import (
    claim_table as claim_table,
    markdown_table as markdown_table,
    records_for as records_for,
    reproduce as reproduce,
    verdict_matrix as verdict_matrix,
)
