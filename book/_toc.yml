format: jb-book
root: intro
chapters:
  - file: chapters/01_euler_lagrange
  - file: chapters/02_dkrc_model
  - file: chapters/03_dkrc_control
  - file: chapters/04_lifted_mpc
  - file: chapters/05_ddpg
  - file: chapters/06_strategies
  - file: chapters/07_robustness
  - file: chapters/08_lunar_lander
  - file: chapters/09_sample_efficiency
  - file: chapters/99_report
    sections:
      - file: status
      - file: bibliography
