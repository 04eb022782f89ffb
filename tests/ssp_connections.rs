//! Connections between C test FMUs (tests/common/test_fmu.rs): unit conversion and linear
//! transformations, Integer, Boolean, String and Enumeration values, and the mapping
//! transformations of discrete values.

#[path = "common/test_fmu.rs"]
mod test_fmu;

use diffdrive::master::{Options, Simulation};
use test_fmu::{
    Declared, component, diffdrive, in_system, last, run, s, step, system, system_with,
    two_components,
};

/// a.y (= 6) -> b.u through `connection_inner` (children of the Connection), with units
/// on the two connectors and `units` as the system's ssd:Units.
fn converted(
    from_unit: &str,
    to_unit: &str,
    connection_inner: &str,
    units: &str,
) -> Result<f64, String> {
    let connector = |name: &str, kind: &str, unit: &str| {
        format!(
            "<ssd:Connectors><ssd:Connector name=\"{name}\" kind=\"{kind}\"><ssc:Real unit=\"{unit}\"/></ssd:Connector></ssd:Connectors>"
        )
    };
    let a = component("a", &[("u", "2"), ("gain", "3")]).replace(
        "<ssd:ParameterBindings>",
        &format!(
            "{}<ssd:ParameterBindings>",
            connector("y", "output", from_unit)
        ),
    );
    let b = component("b", &[]).replace(
        "<ssd:ParameterBindings>",
        &format!(
            "{}<ssd:ParameterBindings>",
            connector("u", "input", to_unit)
        ),
    );
    let body = format!(
        "<ssd:System name=\"s\"><ssd:Elements>\n{a}\n{b}\n</ssd:Elements>\n<ssd:Connections><ssd:Connection startElement=\"a\" startConnector=\"y\" endElement=\"b\" endConnector=\"u\">{connection_inner}</ssd:Connection></ssd:Connections></ssd:System>\n<ssd:Units>{units}</ssd:Units>\n<ssd:DefaultExperiment startTime=\"0\" stopTime=\"1\"/>"
    );
    let sys = system(&body);
    let mut sim = Simulation::load(&sys.ssd, step(0.1)).map_err(|e| format!("{e:#}"))?;
    let rec = sim.run_in_memory().map_err(|e| format!("{e:#}"))?;
    Ok(last(&rec, "b.x"))
}

#[test]
fn connections_convert_units_and_apply_linear_transformations() {
    let units = r#"<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
        <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
        <ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>
        <ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit>
        <ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>"#;
    let close = |x: f64, y: f64| (x - y).abs() < 1e-9 * y.abs().max(1.0);
    // b.x integrates b.u over 1 s, so it is b.u.
    assert!(close(converted("m", "m", "", units).unwrap(), 6.0));
    assert!(close(converted("m", "mm", "", units).unwrap(), 6000.0));
    assert!(close(converted("mm", "m", "", units).unwrap(), 0.006));
    assert!(close(converted("degC", "K", "", units).unwrap(), 279.15));
    // The transformation is the conversion: factor * start + offset.
    let linear = r#"<ssc:LinearTransformation factor="2" offset="1"/>"#;
    assert!(close(converted("m", "m", linear, units).unwrap(), 13.0));
    assert!(close(converted("m", "mm", linear, units).unwrap(), 13.0));
    let e = converted("m", "s", "", units).unwrap_err();
    assert!(
        e.contains("the units 'm' and 's' are incompatible")
            && e.contains("'a.y' [m] -> 'b.u' [s]"),
        "{e}"
    );
    let e = converted("m", "ft", "", units).unwrap_err();
    assert!(
        e.contains("unit 'ft' is not defined in the system's ssd:Units"),
        "{e}"
    );
    let e = converted("m", "m", r#"<ssc:BooleanMappingTransformation/>"#, units).unwrap_err();
    assert!(
        e.contains("ssc:BooleanMappingTransformation on a connection of Real variables"),
        "{e}"
    );
}

#[test]
fn integer_and_boolean_values_cross_connections_and_are_recorded() {
    // a.n (Integer, = a.k + steps) -> b.k; a.nb (Boolean, = !a.b) -> b.b. b.n = b.k + steps.
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="k"/>
           <ssd:Connection startElement="a" startConnector="nb" endElement="b" endConnector="b"/>"#,
        "",
    )
    .replacen(
        "<ssv:Integer value=\"0\"/>",
        "<ssv:Integer value=\"5\"/>",
        1,
    );
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["a.n", "b.k", "b.n", "a.nb", "b.b", "b.nb", "a.y"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    // At t = 1: a took 10 steps, so a.n = 15 = b.k, and b.n = 15 + 10.
    assert_eq!(last(&rec, "a.n"), 15.0);
    assert_eq!(last(&rec, "b.k"), 15.0);
    assert_eq!(last(&rec, "b.n"), 25.0);
    // a.b = false, so a.nb = true = b.b, and b.nb = false.
    assert_eq!(
        (last(&rec, "a.nb"), last(&rec, "b.b"), last(&rec, "b.nb")),
        (1.0, 1.0, 0.0)
    );
    assert_eq!(rec.column("b.k").unwrap()[0], 5.0, "without delay at t = 0");
    // By default every output is recorded; Strings as text columns of their own.
    let sim = Simulation::load(&sys.ssd, step(0.1)).unwrap();
    assert!(sim.record_names().contains(&"a.n".to_string()));
    assert!(sim.record_names().contains(&"a.nb".to_string()));
    assert!(!sim.record_names().contains(&"a.s_out".to_string()));
    assert_eq!(sim.text_names(), vec!["a.s_out", "b.s_out"]);
    // Types must agree; Strings are refused with the reason.
    let mixed = two_components(
        r#"<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="u"/>"#,
        "",
    );
    let e = format!(
        "{:#}",
        Simulation::load(&system(&mixed).ssd, step(0.1))
            .err()
            .unwrap()
    );
    assert!(e.contains("'a.n' is an Integer but 'b.u' is a Real"), "{e}");
}

/// Rows of numbers and, beside each, its recorded Strings.
#[derive(Default)]
struct TextSink {
    rows: Vec<Vec<f64>>,
    texts: Vec<Vec<String>>,
}

impl diffdrive::output::RowSink for TextSink {
    fn row(&mut self, row: &[f64]) -> anyhow::Result<()> {
        self.rows.push(row.to_vec());
        Ok(())
    }
    fn text_row(&mut self, texts: &[String]) -> anyhow::Result<()> {
        self.texts.push(texts.to_vec());
        Ok(())
    }
}

#[test]
fn strings_cross_connections_and_are_recorded_as_quoted_text() {
    // a.s_out (= a.s, bound to a text with a quote, a comma and a line break) -> b.s.
    let text = "say \"hi\", then\nbye";
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="s_out" endElement="b" endConnector="s"/>"#,
        "",
    )
    .replacen(
        "<ssv:String value=\"\"/>",
        "<ssv:String value=\"say &quot;hi&quot;, then&#10;bye\"/>",
        1,
    );
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["b.s", "a.y", "b.s_out", "b.string_sets"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.header(), vec!["time", "a.y", "b.string_sets"]);
    assert_eq!(sim.text_names(), vec!["b.s", "b.s_out"]);
    let mut sink = TextSink::default();
    sim.run(&mut sink).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sink.rows.len(), 11);
    assert_eq!(sink.texts.len(), 11);
    for t in &sink.texts {
        assert_eq!(t, &vec![text.to_string(), text.to_string()]);
    }
    // The binding's Set at load and again after fmi2SetupExperiment, then the connection's
    // once: an unchanged String is not sent again.
    assert_eq!(sink.rows.last().unwrap()[2], 3.0);
    // The in-memory recording keeps the numbers.
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(rec.header, vec!["time", "a.y", "b.string_sets"]);

    // simulate writes every output, the Strings last and quoted as RFC 4180 asks.
    let tmp = tempfile::tempdir().unwrap();
    let out = sys.dir.path().join("out.csv");
    let result = diffdrive(
        &["simulate", s(&sys.ssd), "--step", "0.5", "-o", s(&out)],
        tmp.path(),
    );
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let csv = std::fs::read_to_string(&out).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.ends_with(",a.s_out,b.s_out"), "{header}");
    let quoted = "\"say \"\"hi\"\", then\nbye\"";
    assert_eq!(
        csv.matches(&format!(",{quoted},{quoted}\n")).count(),
        3,
        "{csv}"
    );

    // A String loop (s_out = s both ways) broken by --loops delay: each connection takes
    // the text its output had when the point began (Initialization Mode's at the first),
    // so "x" and "" trade places at every point, the first included.
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="s_out" endElement="b" endConnector="s"/>
           <ssd:Connection startElement="b" startConnector="s_out" endElement="a" endConnector="s"/>"#,
        "",
    )
    .replacen("<ssv:String value=\"\"/>", "<ssv:String value=\"x\"/>", 1);
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        delay_loops: true,
        record: Some(["a.s", "b.s"].map(String::from).to_vec()),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let mut sink = TextSink::default();
    sim.run(&mut sink).unwrap_or_else(|e| panic!("{e:#}"));
    for (k, t) in sink.texts.iter().enumerate() {
        let (a, b) = if k % 2 == 0 { ("", "x") } else { ("x", "") };
        assert_eq!(t, &vec![a.to_string(), b.to_string()], "point {k}");
    }
}

#[test]
fn enumerations_bind_by_item_name_and_cross_connections() {
    let with_enums = Declared {
        enumerations: true,
        ..Declared::default()
    };
    // a.mode = "high" (7), so a.mode_out = 7 + steps; it feeds b.mode (an Enumeration too).
    let a = component("a", &[]).replace(
        "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
        "<ssv:Parameter name=\"mode\"><ssv:Enumeration value=\"high\"/></ssv:Parameter>",
    );
    let b = component("b", &[]).replace(
        "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
        "",
    );
    let body = in_system(
        &format!("{a}\n{b}"),
        r#"<ssd:Connection startElement="a" startConnector="mode_out" endElement="b" endConnector="mode"/>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system_with("", &body, &with_enums);
    let rec = run(&sys, step(0.1));
    assert_eq!(rec.column("a.mode_out").unwrap()[0], 7.0);
    assert_eq!(last(&rec, "a.mode_out"), 17.0);
    assert_eq!(
        last(&rec, "b.mode_out"),
        27.0,
        "b.mode = a.mode_out = 17, plus 10 steps"
    );
    // An item the type does not have, and an Enumeration joined to an Integer.
    let bad = system_with(
        "",
        &body.replace("value=\"high\"", "value=\"max\""),
        &with_enums,
    );
    let e = format!("{:#}", Simulation::load(&bad.ssd, step(0.1)).err().unwrap());
    assert!(
        e.contains("parameter 'a.mode': 'max' is no item of its Enumeration type Mode"),
        "{e}"
    );
    let mixed = system_with(
        "",
        &body.replace("endConnector=\"mode\"", "endConnector=\"k\""),
        &with_enums,
    );
    let e = format!(
        "{:#}",
        Simulation::load(&mixed.ssd, step(0.1)).err().unwrap()
    );
    assert!(
        e.contains("'a.mode_out' is an Enumeration but 'b.k' is an Integer"),
        "{e}"
    );
}

#[test]
fn mapping_transformations_map_integer_boolean_and_enumeration_values() {
    let with_enums = Declared {
        enumerations: true,
        ..Declared::default()
    };
    let a = component("a", &[]).replace(
        "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
        "<ssv:Parameter name=\"mode\"><ssv:Enumeration value=\"high\"/></ssv:Parameter>",
    );
    let strip = |c: String| {
        c.replace(
            "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
            "",
        )
        .replace(
            "<ssv:Parameter name=\"b\"><ssv:Boolean value=\"false\"/></ssv:Parameter>",
            "",
        )
    };
    let (b, c) = (strip(component("b", &[])), strip(component("c", &[])));
    let body = in_system(
        &format!("{a}\n{b}\n{c}"),
        r#"<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="k">
             <ssc:IntegerMappingTransformation><ssc:MapEntry source="7" target="100"/></ssc:IntegerMappingTransformation></ssd:Connection>
           <ssd:Connection startElement="a" startConnector="nb" endElement="b" endConnector="b">
             <ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation></ssd:Connection>
           <ssd:Connection startElement="a" startConnector="mode_out" endElement="c" endConnector="mode">
             <ssc:EnumerationMappingTransformation><ssc:MapEntry source="high" target="low"/></ssc:EnumerationMappingTransformation></ssd:Connection>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system_with("", &body, &with_enums);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["a.n", "b.k", "a.nb", "b.b", "c.mode"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    let col = |n: &str| rec.column(n).unwrap();
    // a.n = 7 at t = 0 is mapped to 100; 8, 9, ... pass unchanged.
    assert_eq!((col("a.n")[0], col("b.k")[0]), (7.0, 100.0));
    assert_eq!((col("a.n")[1], col("b.k")[1]), (8.0, 8.0));
    // a.nb = true is mapped to false.
    assert_eq!((col("a.nb")[0], col("b.b")[0]), (1.0, 0.0));
    // a.mode_out = high (7) is mapped to low (1).
    assert_eq!(col("c.mode")[0], 1.0);
    // A mapping of the wrong kind, and an entry that is no item.
    let wrong = body.replacen(
        "IntegerMappingTransformation",
        "BooleanMappingTransformation",
        2,
    );
    let e = format!(
        "{:#}",
        Simulation::load(&system_with("", &wrong, &with_enums).ssd, step(0.1))
            .err()
            .unwrap()
    );
    assert!(
        e.contains("ssc:BooleanMappingTransformation on a connection of Integer variables"),
        "{e}"
    );
    let no_item = body.replace("target=\"low\"", "target=\"medium\"");
    let e = format!(
        "{:#}",
        Simulation::load(&system_with("", &no_item, &with_enums).ssd, step(0.1))
            .err()
            .unwrap()
    );
    assert!(
        e.contains("map entry value 'medium' is not an item of the type of 'c.mode'"),
        "{e}"
    );
}
