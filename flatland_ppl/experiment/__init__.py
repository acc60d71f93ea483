"""The human experiment (the paper's web study): a static jsPsych 8 site built from stimuli (``build``), a server
that assigns subjects and stores every trial in SQLite (``server``), the export of a human-response CSV for
``flatland evaluate --humans`` (``export``), and the choice of stimuli from a generated pool (``select``)."""
