format: jb-book
root: intro
chapters:
  - file: chapters/01_euler_lagrange
  - file: chapters/02_dkrc_model
  - file: chapters/03_dkrc_control
  - file: chapters/04_ddpg
  - file: chapters/05_strategies
  - file: chapters/06_robustness
  - file: chapters/07_lunar_lander
  - file: chapters/08_sample_efficiency
  - file: chapters/99_report
    sections:
      - file: status
      - file: bibliography
