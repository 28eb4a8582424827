//! `yieldsweep-server`: see `yieldsweep_server::Config` for flags and environment variables.

use clap::Parser;
use tracing_subscriber::EnvFilter;
use yieldsweep_server::config::LogFormat;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let config = yieldsweep_server::Config::parse();
    // Logs go to stderr; `YIELDSWEEP_LOG` (else `RUST_LOG`) takes a tracing filter (`debug`,
    // `yieldsweep_server=debug`...).
    let filter = EnvFilter::try_from_env("YIELDSWEEP_LOG")
        .or_else(|_| EnvFilter::try_from_default_env())
        .unwrap_or_else(|_| EnvFilter::new("info"));
    let logs = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    match config.log_format {
        LogFormat::Text => logs.init(),
        LogFormat::Json => logs.json().with_current_span(true).init(),
    }
    yieldsweep_server::serve(config).await
}
