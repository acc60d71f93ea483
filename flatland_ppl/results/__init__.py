"""What a person reads of a GSPI run: summaries (``summary`` for the grid, ``particles`` for continuous
strengths), ArviZ DataTrees (``datatree``), figures (``plots``) and the files of a result folder
(``outputs``).

Imports the GSPI wing below it; imported by the evaluation and the command line.
"""
