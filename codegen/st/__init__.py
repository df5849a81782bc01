"""IEC 61131-3 Structured Text of the controller, for PLCs that take no C.

* :mod:`codegen.st.law` -- a design function as a function block, printed
  from its CasADi instruction list (:mod:`design.instructions`, the walk the
  notebooks' LaTeX prints too);
* :mod:`codegen.st.pou` -- the function block as data and as ``.st`` text;
* :mod:`codegen.st.plcopen` -- the same blocks as PLCopen XML (TC6 v2.01);
* :mod:`codegen.st.project` -- what ``hydrosmc export st`` writes.
"""
