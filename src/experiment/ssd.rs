//! The systems (SSD) the experiment writes or edits.

use std::path::Path;

use anyhow::{Result, anyhow, bail};

/// `ssd` with a `weights_file` binding on the component `component`.
pub fn bind_weights_file(ssd: &str, component: &str, weights: &Path) -> Result<String> {
    let start = ssd
        .find(&format!("<ssd:Component name=\"{component}\""))
        .ok_or_else(|| anyhow!("no component {component} in the system"))?;
    let close = "</ssd:Connectors>";
    let at = start
        + ssd[start..]
            .find(close)
            .ok_or_else(|| anyhow!("component {component} has no connectors"))?
        + close.len();
    let path = weights.display().to_string();
    if path.contains(['"', '<', '&']) {
        bail!("{path}: a path with XML special characters");
    }
    let binding = format!(
        "\n        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>\n          \
         <ssv:ParameterSet version=\"1.0\" name=\"weights\"><ssv:Parameters>\n            \
         <ssv:Parameter name=\"weights_file\"><ssv:String value=\"{path}\"/></ssv:Parameter>\n          \
         </ssv:Parameters></ssv:ParameterSet>\n        \
         </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    );
    Ok(format!("{}{binding}{}", &ssd[..at], &ssd[at..]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_file_binding_goes_into_the_named_component() {
        let ssd = "<ssd:Component name=\"nn_R\" source=\"a\">\n<ssd:Connectors>\n</ssd:Connectors>\n\
                   </ssd:Component><ssd:Component name=\"nn_L\" source=\"a\">\n\
                   <ssd:Connectors></ssd:Connectors></ssd:Component>";
        let out = bind_weights_file(ssd, "nn_L", Path::new("/w/l.json")).unwrap();
        let at = out.find("weights_file").unwrap();
        assert!(at > out.find("name=\"nn_L\"").unwrap());
        assert!(out.contains("<ssv:String value=\"/w/l.json\"/>"));
        assert_eq!(out.matches("ParameterBindings>").count(), 2);
        assert!(bind_weights_file(ssd, "nn_X", Path::new("/w")).is_err());
        assert!(bind_weights_file(ssd, "nn_R", Path::new("/a\"b")).is_err());
    }
}
