format: jb-book
root: intro
chapters:
  - file: chapters/01_euler_lagrange
  - file: chapters/99_report
