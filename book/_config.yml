title: "Model-based vs model-free control, reproduced"
author: "The dkrc companion"
copyright: "2026"
logo: ""
only_build_toc_files: true

execute:
  # Notebooks are executed by papermill (python -m dkrc_lib run), never by the build.
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence

# The references of every chapter (sphinxcontrib-bibtex); the list is the page "References".
bibtex_bibfiles:
  - references.bib

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline
  local_extensions:
    unique_scripts: _ext/
    figure_alt: _ext/
  config:
    bibtex_reference_style: author_year
    # sources are published as they are (a chapter's .ipynb), for the download button
    html_sourcelink_suffix: ""
    nb_merge_streams: true
    html_show_copyright: false
    html_context:
      default_mode: light  # without it the theme logs "Got invalid theme mode" as a console error
    numfig: true
    suppress_warnings: ["mystnb.unknown_mime_type"]
    html_theme_options:
      use_download_button: true  # each page offers its notebook (.ipynb) or source
      use_fullscreen_button: false
      use_repository_button: false
      use_issues_button: false
      use_edit_page_button: false
      launch_buttons: {}

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  comments:
    hypothesis: false
    utterances: false

launch_buttons:
  binderhub_url: ""
  colab_url: ""
  thebe: false

latex:
  latex_documents:
    targetname: book.tex
