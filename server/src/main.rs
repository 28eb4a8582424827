//! `yieldsweep-server`: see `yieldsweep_server::Config` for flags and environment variables.

use clap::Parser;
use tracing_subscriber::EnvFilter;

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let config = yieldsweep_server::Config::parse();
    // Logs go to stderr; `YIELDSWEEP_LOG` takes a tracing filter (`debug`, `yieldsweep_server=debug`...).
    let filter = EnvFilter::try_from_env("YIELDSWEEP_LOG").unwrap_or_else(|_| EnvFilter::new("info"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    yieldsweep_server::serve(config).await
}
