"""The ``taskspace`` command line: ``paper``, ``simulate``, ``compare``, ``identify``, ``sweep``.

Every command writes its files under the folder given by ``--out`` and nowhere else.
Errors are one line on stderr, ``taskspace: error: <what is wrong and how to fix it>``,
without a traceback. Exit codes: 0 success; 2 a usage error (bad option or value, missing
or malformed input file, unknown example robot or frame, a mapping the task cannot use,
an output name that would escape ``--out``, an ``--out`` that cannot be created); 1 a
failure of the run itself (simulation diverged, data that cannot determine the parameters,
a file that cannot be written, every mapping of ``compare`` refused).
Progress bars go to stderr, only when it is a terminal and ``--quiet`` is not given.
``python -m taskspace`` runs the same program.

One module per subcommand (:mod:`.paper`, :mod:`.simulate`, :mod:`.compare`,
:mod:`.identify`, :mod:`.sweep`, :mod:`.examples`), each with ``add_parser(subparsers)``
and ``run(args)``; what they share is in ``_common`` (usage errors, ``--out``) and ``_arm``
(the arm options); ``_main`` builds the parser and turns errors into one line.
"""

from __future__ import annotations

from ._common import UsageError, output_path
from ._main import build_parser, main

__all__ = ["UsageError", "build_parser", "main", "output_path"]
