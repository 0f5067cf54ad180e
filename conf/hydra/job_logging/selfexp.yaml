# The apps' messages: plain lines on the console (stdout; warnings and errors on stderr, with their level),
# and time-stamped in the job's log file (<run dir>/train.log, <analysis dir>/run.log),
# so a run directory records what its job said (resumes, phase outcomes, the closing table). Progress bars
# stay on the terminal. (The replay app keeps Hydra's default: every line stamped, on stdout and play.log.)
version: 1
formatters:
  console:
    (): selfexp.applog.ConsoleFormatter
  stamped:
    format: '[%(asctime)s][%(name)s][%(levelname)s] %(message)s'
filters:
  below_warning:
    (): selfexp.applog.BelowWarning
handlers:
  console:
    class: logging.StreamHandler
    formatter: console
    filters: [below_warning]
    stream: ext://sys.stdout
  console_err:
    class: logging.StreamHandler
    formatter: console
    level: WARNING
    stream: ext://sys.stderr
  file:
    class: selfexp.applog.LogFile
    formatter: stamped
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    # created at the first message, so a command refused at start-up leaves no empty log behind
    delay: true
root:
  level: INFO
  handlers: [console, console_err, file]
disable_existing_loggers: false
